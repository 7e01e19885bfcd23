# Unimation PUMA 560, standard DH, as in Corke's Robotics Toolbox (mdl_puma560,
# after Corke & Armstrong-Helouvry 1994); joint limits from the same model.
dh: 1
name: PUMA 560 (Corke, standard DH)
convention: standard
units: {length: m, angle: deg}
rows:
  - {name: j1, a: 0.0,    alpha: 90,  d: 0.0,     limits: [-160, 160]}
  - {name: j2, a: 0.4318, alpha: 0,   d: 0.0,     limits: [-45, 225]}
  - {name: j3, a: 0.0203, alpha: -90, d: 0.15005, limits: [-225, 45]}
  - {name: j4, a: 0.0,    alpha: 90,  d: 0.4318,  limits: [-110, 170]}
  - {name: j5, a: 0.0,    alpha: -90, d: 0.0,     limits: [-100, 100]}
  - {name: j6, a: 0.0,    alpha: 0,   d: 0.0,     limits: [-266, 266]}
# Laser-tracker reflectors on a plate ~50 mm in front of the flange (tool frame, m).
markers:
  smr1: [0.06, 0.0, 0.05]
  smr2: [-0.03, 0.052, 0.05]
  smr3: [-0.03, -0.052, 0.05]

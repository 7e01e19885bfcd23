# Franka Emika Panda / Franka Research 3: Franka's modified-DH (Craig) table,
# flange 0.107 m along the last z axis; joint limits of the Panda datasheet.
dh: 1
name: Franka Panda / FR3 (modified DH, flange)
convention: modified
units: {length: m, angle: rad}
rows:
  - {name: joint1, a: 0.0,     d: 0.333, alpha: 0.0,                 limits: [-2.8973, 2.8973]}
  - {name: joint2, a: 0.0,     d: 0.0,   alpha: -1.5707963267948966, limits: [-1.7628, 1.7628]}
  - {name: joint3, a: 0.0,     d: 0.316, alpha: 1.5707963267948966,  limits: [-2.8973, 2.8973]}
  - {name: joint4, a: 0.0825,  d: 0.0,   alpha: 1.5707963267948966,  limits: [-3.0718, -0.0698]}
  - {name: joint5, a: -0.0825, d: 0.384, alpha: -1.5707963267948966, limits: [-2.8973, 2.8973]}
  - {name: joint6, a: 0.0,     d: 0.0,   alpha: 1.5707963267948966,  limits: [-0.0175, 3.7525]}
  - {name: joint7, a: 0.088,   d: 0.0,   alpha: 1.5707963267948966,  limits: [-2.8973, 2.8973]}
tool: {position: [0.0, 0.0, 0.107]}
markers:
  smr1: [0.06, 0.0, 0.05]
  smr2: [-0.03, 0.052, 0.05]
  smr3: [-0.03, -0.052, 0.05]

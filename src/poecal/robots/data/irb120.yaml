# ABB IRB 120, POE form from the datasheet geometry (mm): J2 290 mm above the
# base, upper arm 270 mm, J3-J4 offset 70 mm, forearm 302 mm, wrist to flange
# 72 mm.  Zero = ABB calibration position; tool0 z out of the flange, x down.
# Joint limits from the datasheet (working range).
poecal: 1
name: ABB IRB 120 (datasheet geometry)
units: {length: mm, angle: deg}
joints:
  - {name: j1, type: revolute, axis: [0, 0, 1], point: [0, 0, 0],     limits: [-165, 165]}
  - {name: j2, type: revolute, axis: [0, 1, 0], point: [0, 0, 290],   limits: [-110, 110]}
  - {name: j3, type: revolute, axis: [0, 1, 0], point: [0, 0, 560],   limits: [-110, 70]}
  - {name: j4, type: revolute, axis: [1, 0, 0], point: [0, 0, 630],   limits: [-160, 160]}
  - {name: j5, type: revolute, axis: [0, 1, 0], point: [302, 0, 630], limits: [-120, 120]}
  - {name: j6, type: revolute, axis: [1, 0, 0], point: [0, 0, 630],   limits: [-400, 400]}
tool:
  position: [374, 0, 630]
  matrix: [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
markers:
  smr1: [60.0, 0.0, 50.0]
  smr2: [-30.0, 52.0, 50.0]
  smr3: [-30.0, -52.0, 50.0]

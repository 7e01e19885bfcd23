# A 4-axis RRPR SCARA with Epson LS3-401S-like numbers (not a verified datasheet
# model): arms 175 mm + 225 mm, 150 mm quill stroke (positive = down), base
# frame on the J1 axis at the height of the quill tip at the top of its stroke.
# Tool frame z points down (along the quill).
poecal: 1
name: SCARA RRPR (Epson LS3-like)
units: {length: mm, angle: deg}
joints:
  - {name: j1, type: revolute,  axis: [0, 0, 1],  point: [0, 0, 0],   limits: [-132, 132]}
  - {name: j2, type: revolute,  axis: [0, 0, 1],  point: [175, 0, 0], limits: [-141, 141]}
  - {name: j3, type: prismatic, axis: [0, 0, -1],                     limits: [0, 150]}
  - {name: j4, type: revolute,  axis: [0, 0, 1],  point: [400, 0, 0], limits: [-360, 360]}
tool:
  position: [400, 0, 0]
  matrix: [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
markers:
  smr1: [60.0, 0.0, 50.0]
  smr2: [-30.0, 52.0, 50.0]
  smr3: [-30.0, -52.0, 50.0]

# Universal Robots UR10, modified DH (Craig) as in pybotics (MIT), millimetres.
# Rows are pybotics' [alpha, a, theta_offset, d]; no base or tool transform.
# max_speed (rad/s): the <limit velocity> of ros-industrial's ur_description UR10 URDF
# (ur10.urdf.xacro: 2.16, 2.16, 3.15, 3.2, 3.2, 3.2).
dh: 1
name: UR10 (pybotics modified DH)
convention: modified
units: {length: mm, angle: rad}
rows:
  - {name: shoulder_pan,  alpha: 0.0,                 a: 0.0,   theta_offset: 0.0,               d: 118.0, limits: [-6.283185307179586, 6.283185307179586], max_speed: 2.16}
  - {name: shoulder_lift, alpha: 1.5707963267948966,  a: 0.0,   theta_offset: 3.141592653589793, d: 0.0,   limits: [-6.283185307179586, 6.283185307179586], max_speed: 2.16}
  - {name: elbow,         alpha: 0.0,                 a: 612.7, theta_offset: 0.0,               d: 0.0,   limits: [-6.283185307179586, 6.283185307179586], max_speed: 3.15}
  - {name: wrist_1,       alpha: 0.0,                 a: 571.6, theta_offset: 0.0,               d: 163.9, limits: [-6.283185307179586, 6.283185307179586], max_speed: 3.2}
  - {name: wrist_2,       alpha: -1.5707963267948966, a: 0.0,   theta_offset: 0.0,               d: 115.7, limits: [-6.283185307179586, 6.283185307179586], max_speed: 3.2}
  - {name: wrist_3,       alpha: 1.5707963267948966,  a: 0.0,   theta_offset: 3.141592653589793, d: 92.2,  limits: [-6.283185307179586, 6.283185307179586], max_speed: 3.2}
markers:
  smr1: [60.0, 0.0, 50.0]
  smr2: [-30.0, 52.0, 50.0]
  smr3: [-30.0, -52.0, 50.0]

# The robot's cell for the README's campaign (docs/formats.md, "The cell file"):
# the floor the UR10 stands on and the controller cabinet behind it, in the base frame.
cell: 1
frame: base
floor: 0.0
obstacles:
  - box: {center: [-0.9, 0.0, 0.5], size: [0.4, 0.6, 1.0]}   # the controller cabinet

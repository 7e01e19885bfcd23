cell: 1
obstacles:
  - box: {center: [0.8, 0, 0.5], size: [0.3, 1.0, 1.0]}

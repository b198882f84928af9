# expect 6:45 a block needs upper > lower on every axis (axis y
spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, -0.1, 0.1]}
outputs: [water]

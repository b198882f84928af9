# expect 7:3 needs parameter 'domain_lower'
spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
outputs: [sim]

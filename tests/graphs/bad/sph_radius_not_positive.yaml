# expect 11:24 must be >= 1e-06
spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
    params:
      particle_radius: -0.01
      domain_lower: [-1, -1, -1]
      domain_upper: [1, 1, 1]
outputs: [sim]

# expect 12:7 dt_max (1e-05 s) is smaller than dt_min (0.0001 s)
# and set dt_max >= dt_min
spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
    params:
      dt_max: 1e-5
      dt_min: 1e-4
      domain_lower: [-1, -1, -1]
      domain_upper: [1, 1, 1]
outputs: [sim]

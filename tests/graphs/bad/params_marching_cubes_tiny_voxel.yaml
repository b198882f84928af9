# expect 18:26 parameter 'voxel_size' of node 'surface' (MarchingCubes): value must be >= 1e-04, got 1e-06
# and give a float in [1e-04, 100], in m
spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
    params: {domain_lower: [-1, -1, -1], domain_upper: [1, 1, 1], duration: 0.1}
  play:
    type: Replay
    inputs: {frames: sim.frames}
  surface:
    type: MarchingCubes
    inputs: {particles: play.particles}
    params: {voxel_size: 1e-6}
outputs: [surface]

# expect 14:25 output 'sim.frames' (SPHSolver) is particle_frames but input 'surface.particles' (MarchingCubes) takes particles
# and add 'replay: {type: Replay, inputs: {frames: sim.frames}}' and connect 'replay.particles' here
spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
    params: {domain_lower: [-0.1, -0.1, -0.1], domain_upper: [0.2, 0.2, 0.2], duration: 0.1}
  surface:
    type: MarchingCubes
    inputs: {particles: sim.frames}
outputs: [surface]

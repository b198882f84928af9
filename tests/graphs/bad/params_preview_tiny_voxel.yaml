# expect 15:26 parameter 'voxel_size' of node 'look' (Preview): value must be >= 1e-04, got 1e-06
# and give a float in [1e-04, 100], in m
# and parameter 'particle_radius' of node 'look' (Preview): value must be >= 1e-04
spillway: 1
nodes:
  read:
    type: ParticleReader
    params: {path: "in/p.{frame:04d}.ply", last: 1}
  play:
    type: Replay
    inputs: {frames: read.frames}
  look:
    type: Preview
    inputs: {particles: play.particles}
    params: {voxel_size: 1e-6, particle_radius: 1e-6}
outputs: [look]

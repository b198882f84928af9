# expect 15:14 parameter 'voxel_size' of node 'look' (Preview)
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
    # Preview 2 rasterises: voxel_size (of the level sets it used to render) is gone, and a graph
    # that still sets it is told so rather than having it silently ignored.
    params: {voxel_size: 1e-6, particle_radius: 0.01}
outputs: [look]

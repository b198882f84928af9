# expect 14:24 parameter 'particle_radius' of node 'look' (Preview): value must be >= 1e-04, got 2e-05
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
    params:
      particle_radius: 0.00002
outputs: [look]

# expect 7:20 input file
# and none.0000.ply' not found (file 1 of the 4
spillway: 1
nodes:
  read:
    type: ParticleReader
    params: {path: "in/none.{frame:04d}.ply", last: 3, fps: 10}
  play:
    type: Replay
    inputs: {frames: read.frames}
outputs: [play]

# Endless water from a simulation made outside Spillway (the paper's own workflow: it simulated in
# RealFlow). The frames are a Houdini-style cache: binary PLY, Y-up, metres, numbered from 1, with
# x y z, vx vy vz and id. Make them first (an analytic sheet of water running off an edge, 150
# frames at 30 fps), then run the graph, from the repository root:
#
#   /usr/bin/python3 tools/make_import_example.py   # writes graphs/out/import_frames/source/fluid.0001.ply ...
#   build/bin/spillway run graphs/import_frames.yaml
#
# For frames of your own, change `path`, `first`, `last` and `fps`, set `up_axis` to your package's
# (y for Houdini, Maya and Blender's exporters; z for Spillway and SPlisHSPlasH scenes set up Z-up)
# and `scale` to metres per file unit (0.01 for centimetres); move the capture box across your flow.
spillway: 1
description: Endless water from particle frames simulated outside Spillway (ParticleReader -> CaptureBox -> ... -> endless).
frames: 0:149   # the endless frames written; any range works
nodes:
  source:
    type: ParticleReader
    params:
      path: "out/import_frames/source/fluid.{frame:04d}.ply"
      first: 1        # Houdini's $F starts at 1
      last: 150
      fps: 30
      up_axis: y      # the cache is Y-up: turned so that its +y is Spillway's +z
      scale: 1.0      # metres per file unit
      ids: id         # the stable particle ids CaptureBox follows (auto would find it too)
  capture:   # across the channel, 0.5 m before the edge (Spillway's axes: z up, the channel along +x)
    type: CaptureBox
    inputs: {frames: source.frames}
    params: {box_lower: [-0.6, -0.2, -0.05], box_upper: [-0.4, 0.2, 0.1], n_min: 400, groups: 8}
  db:
    type: GroupDB
    inputs: {frames: source.frames, captures: capture.captures, box: capture.box}
  write_db:
    type: Writer
    inputs: {value: db.db}
    params: {path: out/import_frames/database.h5}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: db.db, similarity: similarity.similarity}
    params: {seed: 3}
  endless:
    type: FrameAssembly
    inputs: {db: db.db, sequence: sequence.sequence}
  write_endless:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/import_frames/endless.{frame:04d}.ply"}
  write_source:   # the imported frames as Spillway sees them (metres, Z-up), in one HDF5 file (--target write_source)
    type: Writer
    inputs: {value: source.frames}
    params: {path: out/import_frames/imported.h5}
outputs: [write_db, write_endless]

# The river (simulation part): an open channel 3 m long and 0.4 m wide, fed at
# its upstream end (closed by a wall) by a 0.4 x 0.12 m inlet at 1.2 m/s; particles that reach the
# downstream end are removed by a terminal half-space. About 15,000 particles in
# flight once the channel has filled; 12 s at 30 fps, so that the database is captured
# from steady flow (the channel fills and the flow settles over the first ~8 s; the capture
# starts at 7.8 s, chosen by start_time: auto).
spillway: 1
description: An endless river - simulation, particle database, sequencing, endless particle frames and surfaces.
frames: 0:299   # the endless frames written (10 s at 30 fps); any range works, e.g. --frames 1000000:1000000
nodes:
  inflow:
    type: Emitter
    params:
      kind: inflow
      shape: box
      center: [0.04, 0.2, 0.08]
      direction: [1, 0, 0]
      width: 0.4
      height: 0.12
      speed: 1.2
  channel:
    type: Boundary
    params: {shape: open_channel, a: [0, 0, 0], b: [3.0, 0.4, 0.4]}
  back_wall:   # closes the upstream end behind the inlet, so no water flows back out of it
    type: Boundary
    inputs: {append: channel.boundaries}
    params: {shape: box, a: [-0.04, -0.04, -0.04], b: [0, 0.44, 0.4]}
  sim:
    type: SPHSolver
    inputs: {emitters: inflow.emitters, boundaries: back_wall.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.2, -0.1, -0.1]
      domain_upper: [3.2, 0.5, 1.0]
      terminal: halfspace
      terminal_point: [2.9, 0, 0]
      terminal_normal: [1, 0, 0]
      duration: 12.0
      fps: 30
  write:   # the source simulation's frames (--target write)
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/river/simulation.{frame:04d}.ply"}
  # The database: groups captured in a box across the channel, 1.5 m downstream, from
  # the first window in which the flow through the box is steady (start_time: auto).
  capture:
    type: CaptureBox
    inputs: {frames: sim.frames}
    params: {box_lower: [1.4, 0.0, 0.0], box_upper: [1.6, 0.4, 0.4], n_min: 600, groups: 20, start_time: auto}
  db:
    type: GroupDB
    inputs: {frames: sim.frames, captures: capture.captures, box: capture.box}
  write_db:
    type: Writer
    inputs: {value: db.db}
    params: {path: out/river/database.h5}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: db.db, similarity: similarity.similarity}
    params: {mode: successor, seed: 7}
  endless:
    type: FrameAssembly
    inputs: {db: db.db, sequence: sequence.sequence}
  write_endless:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/river/endless.{frame:04d}.ply"}
  write_endless_h5:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/river/endless.{frame:04d}.h5"}
  surface:   # the water surface of every endless frame
    type: MarchingCubes
    inputs: {particles: endless.particles}
    params: {kernel_radius: 0.04, voxel_size: 0.01, particle_spacing: 0.02, smoothing: 1}
  write_surface:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/river/surface.{frame:04d}.ply"}
  quality:   # seamlessness against the simulation (--target quality; docs/validation.md)
    type: SequenceQuality
    inputs: {db: db.db, sequence: sequence.sequence, frames: sim.frames}
    params: {frames: 1000, axis: [1, 0, 0], range: [0.3, 2.8], flux_point: [2.0, 0.2, 0.1], flux_normal: [1, 0, 0]}
  write_quality:
    type: Writer
    inputs: {value: quality.quality}
    params: {path: out/river/quality.csv}
  write_profile:
    type: Writer
    inputs: {value: quality.profile}
    params: {path: out/river/profile.csv}
  preview:   # a picture of every endless frame (its surface), to look without a 3D package
    type: Preview
    inputs: {mesh: surface.mesh}
    params: {view_direction: [0.25, -1, 0.9]}   # camera auto frames the whole channel
  write_preview:   # three of them as PNG
    type: Writer
    inputs: {value: preview.image}
    frames: [0, 150, 299]
    params: {path: "out/river/preview.{frame:04d}.png"}
  film:   # all of them as a film (H.264 MP4, real time at the simulation's 30 fps)
    type: Movie
    inputs: {image: preview.image}
    params: {path: out/river/river.mp4, fps: 30}
  surface_series:   # ParaView: open surface.ply.series for the surfaces with their times in seconds
    type: FileSeries
    inputs: {files: write_surface.files}
    params: {path: out/river/surface.ply.series, fps: 30}
outputs: [write_db, write_endless, write_endless_h5, write_surface, write_preview, film, surface_series]

# A waterfall: an open channel whose floor drops 0.4 m at x = 1.2 m, fed upstream at
# 1.0 m/s; particles are removed below the drop's foot. 16 s of simulation (at water's
# viscosity the flow at the brink is steady within 1% from 5.5 s on, the first steady window
# start_time: auto finds; it needs 9.8 s after it), a database of groups captured just before the brink from steady
# flow (so every group carries the fall), sequenced into endless frames, meshed and written.
spillway: 1
description: An endless waterfall - simulation, particle database, sequencing, endless particle frames and surfaces.
frames: 0:299   # the endless frames written (10 s at 30 fps)
nodes:
  inflow:
    type: Emitter
    params: {kind: inflow, shape: box, center: [0.04, 0.2, 0.48], direction: [1, 0, 0], width: 0.4, height: 0.1, speed: 1.0}
  ledge:
    type: Boundary
    params: {shape: ledge, a: [0, 0, 0.4], b: [2.4, 0.4, 0.8], ledge_x: 1.2, drop: 0.4}
  back_wall:   # closes the upstream end behind the inlet
    type: Boundary
    inputs: {append: ledge.boundaries}
    params: {shape: box, a: [-0.04, -0.04, 0.36], b: [0, 0.44, 0.8]}
  sim:
    type: SPHSolver
    inputs: {emitters: inflow.emitters, boundaries: back_wall.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.2, -0.1, -0.1]
      domain_upper: [2.6, 0.5, 1.2]
      terminal: halfspace
      terminal_point: [2.3, 0, 0]
      terminal_normal: [1, 0, 0]
      duration: 16.0
      fps: 30
      expected_max_speed: 6.5   # the fall reaches 5.9 m/s; sets c (65 m/s), which the artificial viscosity scales with
  write:   # the source simulation's frames (--target write)
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/waterfall/simulation.{frame:04d}.ply"}
  # The database: groups captured across the upper channel, 0.4 m before the brink, from
  # the first window in which the flow through the box is steady (start_time: auto).
  capture:
    type: CaptureBox
    inputs: {frames: sim.frames}
    params: {box_lower: [0.8, 0.0, 0.4], box_upper: [1.0, 0.4, 0.8], n_min: 500, groups: 20, start_time: auto}
  db:
    type: GroupDB
    inputs: {frames: sim.frames, captures: capture.captures, box: capture.box}
  write_db:
    type: Writer
    inputs: {value: db.db}
    params: {path: out/waterfall/database.h5}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: db.db, similarity: similarity.similarity}
    params: {mode: successor, seed: 11}
  endless:
    type: FrameAssembly
    inputs: {db: db.db, sequence: sequence.sequence}
  write_endless:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/waterfall/endless.{frame:04d}.ply"}
  surface:   # the water surface of every endless frame
    type: MarchingCubes
    inputs: {particles: endless.particles}
    params: {kernel_radius: 0.04, voxel_size: 0.01, particle_spacing: 0.02, smoothing: 1}
  write_surface:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/waterfall/surface.{frame:04d}.ply"}
  quality:   # seamlessness against the simulation (--target quality)
    type: SequenceQuality
    inputs: {db: db.db, sequence: sequence.sequence, frames: sim.frames}
    params: {frames: 1000, axis: [1, 0, 0], range: [0.3, 2.2], flux_point: [1.6, 0.2, 0.4], flux_normal: [1, 0, 0]}
  write_quality:
    type: Writer
    inputs: {value: quality.quality}
    params: {path: out/waterfall/quality.csv}
  write_profile:
    type: Writer
    inputs: {value: quality.profile}
    params: {path: out/waterfall/profile.csv}
  preview:   # PNG pictures of a few endless frames (their surfaces), to look without a 3D package
    type: Preview
    inputs: {mesh: surface.mesh}
    frames: [0, 150, 299]
    params: {view_direction: [0.25, -1, 0.6]}   # camera auto frames the whole fall
  write_preview:
    type: Writer
    inputs: {value: preview.image}
    params: {path: "out/waterfall/preview.{frame:04d}.png"}
outputs: [write_db, write_endless, write_surface, write_preview]

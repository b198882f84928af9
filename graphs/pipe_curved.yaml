# Flow through a curved pipe (paper Fig. 7, left; simulation part): a pipe of
# radius 0.1 m bending 90 degrees on a 0.5 m arc in the horizontal plane, fed
# by a disk inlet at its start; particles leave at its end (terminal half-space).
# Gravity is along -z, across the pipe. The endless part: a database captured just after the
# inlet, sequenced, and its seams measured along the flow's mean path (the flow turns 90
# degrees, so no single axis runs along it): --target write_quality.
spillway: 1
description: Flow through a curved pipe (source simulation for the blended pipe), endless, its seams measured along the bend.
nodes:
  inflow:
    type: Emitter
    params: {kind: inflow, shape: disk, center: [0.5, 0.02, 0.0], direction: [0, 1, 0], radius: 0.08, speed: 1.5}
  pipe:
    type: Boundary
    params:
      shape: curved_pipe
      a: [0, 0, 0]
      axis: [0, 0, 1]
      start_direction: [1, 0, 0]
      bend_radius: 0.5
      angle: 90
      radius: 0.1
  cap:   # closes the pipe's start behind the inlet
    type: Boundary
    inputs: {append: pipe.boundaries}
    params: {shape: box, a: [0.36, -0.04, -0.14], b: [0.64, 0, 0.14]}
  sim:
    type: SPHSolver
    inputs: {emitters: inflow.emitters, boundaries: cap.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.8, -0.3, -0.3]
      domain_upper: [0.8, 0.8, 0.3]
      terminal: halfspace
      terminal_point: [-0.02, 0, 0]
      terminal_normal: [-1, 0, 0]
      duration: 10.0
      fps: 30
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/pipe_curved/particles.{frame:04d}.ply"}
  capture:   # across the pipe just after the inlet (the pipe starts at (0.5, 0, 0) heading +y)
    type: CaptureBox
    inputs: {frames: sim.frames}
    params: {box_lower: [0.4, 0.1, -0.1], box_upper: [0.6, 0.15, 0.1], n_min: 150, groups: 12}
  db:
    type: GroupDB
    inputs: {frames: sim.frames, captures: capture.captures, box: capture.box}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: db.db, similarity: similarity.similarity}
    params: {seed: 5}
  endless:
    type: FrameAssembly
    inputs: {db: db.db, sequence: sequence.sequence}
  write_endless:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/pipe_curved/endless.{frame:04d}.ply"}
  quality:   # along the arc length of the mean path; the flux plane half way round the bend
    type: SequenceQuality
    inputs: {db: db.db, sequence: sequence.sequence, frames: sim.frames}
    params: {frames: 1000, along: path, flux_point: [0.354, 0.354, 0.0], flux_normal: [-0.707, 0.707, 0.0]}
  write_quality:
    type: Writer
    inputs: {value: quality.quality}
    params: {path: out/pipe_curved/quality.csv}
outputs: [write]

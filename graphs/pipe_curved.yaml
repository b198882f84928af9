# Flow through a curved pipe (paper Fig. 7, left; simulation part): a pipe of
# radius 0.1 m bending 90 degrees on a 0.5 m arc in the horizontal plane, fed
# by a disk inlet at its start; particles leave at its end (terminal half-space).
# Gravity is along -z, across the pipe.
spillway: 1
description: Flow through a curved pipe (source simulation for the blended pipe).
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
      duration: 6.6334
      fps: 30
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/pipe_curved/particles.{frame:04d}.ply"}
outputs: [write]

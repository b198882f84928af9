# Flow through a straight pipe with an obstacle in the middle (paper Fig. 7,
# right; simulation part): a 1.6 m pipe of radius 0.1 m along +x with a sphere
# of radius 0.04 m on its axis at x = 0.8 m.
spillway: 1
description: Flow through a straight pipe around an obstacle (source simulation for the blended pipe).
nodes:
  inflow:
    type: Emitter
    params: {kind: inflow, shape: disk, center: [0.02, 0, 0], direction: [1, 0, 0], radius: 0.08, speed: 1.5}
  pipe:
    type: Boundary
    params: {shape: pipe, a: [0, 0, 0], b: [1.6, 0, 0], radius: 0.1}
  cap:   # closes the pipe's start behind the inlet
    type: Boundary
    inputs: {append: pipe.boundaries}
    params: {shape: box, a: [-0.04, -0.14, -0.14], b: [0, 0.14, 0.14]}
  ball:
    type: Boundary
    inputs: {append: cap.boundaries}
    params: {shape: sphere, a: [0.8, 0, 0], radius: 0.04}
  sim:
    type: SPHSolver
    inputs: {emitters: inflow.emitters, boundaries: ball.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.2, -0.3, -0.3]
      domain_upper: [1.8, 0.3, 0.3]
      terminal: halfspace
      terminal_point: [1.55, 0, 0]
      terminal_normal: [1, 0, 0]
      duration: 6.6334
      fps: 30
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/pipe_obstacle/particles.{frame:04d}.ply"}
outputs: [write]

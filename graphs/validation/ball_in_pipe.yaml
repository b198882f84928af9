# A ball in a pipe at the blended pipe's speed (graphs/pipe_blend.yaml's straight pipe, shortened): water
# enters a pipe of radius 0.1 m at 1.5 m/s and flows round a solid ball of radius 0.04 m (two particle
# spacings) on the axis, 0.34 m downstream of the inlet, at water's viscosity (the defaults).
# tests/test_sph_obstacle.cpp reads the frames and checks that no particle is ever deeper than half a
# particle radius inside the ball. The ball's centre lies between lattice points, as in the blended pipe.
spillway: 1
description: Water round a small ball in a pipe; no particle may enter the ball.
nodes:
  inflow:
    type: Emitter
    params: {kind: inflow, shape: disk, center: [0.02, 0, 0], direction: [1, 0, 0], radius: 0.08, speed: 1.5}
  pipe:
    type: Boundary
    params: {shape: pipe, a: [0, 0, 0], b: [0.7, 0, 0], radius: 0.1}
  cap:   # closes the pipe's start behind the inlet
    type: Boundary
    inputs: {append: pipe.boundaries}
    params: {shape: box, a: [-0.04, -0.14, -0.14], b: [0, 0.14, 0.14]}
  ball:
    type: Boundary
    inputs: {append: cap.boundaries}
    params: {shape: sphere, a: [0.36, 0, 0], radius: 0.04}
  sim:
    type: SPHSolver
    inputs: {emitters: inflow.emitters, boundaries: ball.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.2, -0.3, -0.3]
      domain_upper: [0.9, 0.3, 0.3]
      terminal: halfspace
      terminal_point: [0.65, 0, 0]
      terminal_normal: [1, 0, 0]
      duration: 2.0
      fps: 30
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/ball_in_pipe/frame.{frame:04d}.h5"}
outputs: [write]

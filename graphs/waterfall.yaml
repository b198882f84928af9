# A waterfall (simulation part): an open channel whose floor drops 0.4 m at
# x = 1.2 m, fed upstream at 1.0 m/s; particles are removed below the drop's foot.
spillway: 1
description: A waterfall's source simulation (ledge, inflow, terminal boundary).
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
      duration: 6.6334
      fps: 30
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/waterfall/particles.{frame:04d}.ply"}
outputs: [write]

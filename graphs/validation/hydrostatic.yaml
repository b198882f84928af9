# Hydrostatic tank: a 0.4 x 0.4 m box filled 0.4 m deep, left to settle.
# Validation: the floor pressure against rho0 g H and the density error against
# the solver's tolerance (docs/validation.md; `spillway sweep` varies the
# resolution and the method).
spillway: 1
description: Water at rest in a box (hydrostatic validation).
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.4, 0.4, 0.4]}
  tank:
    type: Boundary
    params: {shape: box_container, a: [0, 0, 0], b: [0.4, 0.4, 0.6]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters, boundaries: tank.boundaries}
    params:
      method: dfsph
      particle_radius: 0.01
      domain_lower: [-0.1, -0.1, -0.1]
      domain_upper: [0.5, 0.5, 1.0]
      duration: 1.0
      fps: 10
      settle_time: 0.3
      # The floor under the tank's centre, two spacings in from the walls,
      # averaged over the last 0.5 s; rho0 g H = 1000 * 9.81 * 0.4 Pa.
      gauge_lower: [0.04, 0.04, -0.05]
      gauge_upper: [0.36, 0.36, 0.0]
      gauge_from: 0.5
      gauge_expected: 3924.0
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/hydrostatic/frame.{frame:04d}.ply"}
outputs: [write]

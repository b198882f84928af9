# Dam break (Martin and Moyce 1952, n^2 = 2): a water column a = 0.1 m wide and
# 2a high at the left wall of a 0.8 m long tank, released at t = 0; a thin slab
# (0.06 m deep) so the flow is 2-D-like. Compare the surge-front position
# Z = x / a against T = t sqrt(2 g / a) with ../../../shared/data/martin_moyce_1952.csv
# (docs/validation.md).
spillway: 1
description: Dam break with a column twice as high as wide (validation).
nodes:
  column:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.06, 0.2]}
  tank:
    type: Boundary
    params: {shape: box_container, a: [0, 0, 0], b: [0.8, 0.06, 0.3]}
  sim:
    type: SPHSolver
    inputs: {emitters: column.emitters, boundaries: tank.boundaries}
    params:
      particle_radius: 0.0025
      domain_lower: [-0.05, -0.05, -0.05]
      domain_upper: [0.85, 0.11, 0.5]
      duration: 0.5
      fps: 100
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/dam_break/particles.{frame:04d}.ply"}
outputs: [write]

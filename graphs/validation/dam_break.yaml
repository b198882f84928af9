# Dam break (Martin and Moyce 1952, n^2 = 2): a water column a = 0.1 m wide and
# 2a high at the left wall of a 0.8 m long tank, released at t = 0; a thin slab
# (0.06 m deep) so the flow is 2-D-like. The SurgeFront node compares the
# surge-front position Z = x / a against T = t sqrt(2 g / a) with
# martin_moyce_1952.csv (Table 2) for T = 0.4 to 3.3, i.e. t up to 0.236 s,
# and the residual column height at the wall H = eta / (2a) against
# T = t sqrt(g / a) (Table 6) for T = 0.56 to 7.40, i.e. t up to 0.747 s
# (docs/validation.md). It also fits the start delay that best matches the
# front (front_best_delay: the gate's opening delays the experiment's water).
#
#   spillway run graphs/validation/dam_break.yaml --report dam_break.json
#   spillway run graphs/validation/dam_break.yaml --target particles   # PLY frames too
spillway: 1
description: Dam break with a column twice as high as wide (validation against Martin and Moyce 1952).
nodes:
  column:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.06, 0.2]}
  tank:
    type: Boundary
    params: {shape: box_container, a: [0, 0, 0], b: [0.8, 0.06, 0.6]}   # walls high enough for the run-up at x = 0.8
  sim:
    type: SPHSolver
    inputs: {emitters: column.emitters, boundaries: tank.boundaries}
    params:
      particle_radius: 0.0025
      domain_lower: [-0.05, -0.05, -0.05]
      domain_upper: [0.85, 0.11, 0.8]
      duration: 0.82     # Table 6 ends at T = 7.4, t = 0.747 s (Table 2 at t = 0.236 s); 10% margin
      fps: 200
  front:
    type: SurgeFront
    inputs: {frames: sim.frames}
    params:
      reference: martin_moyce_1952.csv
      column_width: 0.1
      wall_x: 0.0
      particle_radius: 0.0025   # keep equal to sim.particle_radius
      floor_z: 0.0
      tongue_height: 0.05       # a / 2: splashes above the tongue do not count
      column_height: 0.2        # n^2 a = 2a: H = eta / column_height
      height_strip: 0           # 0 = 4 x particle_radius: eta over the two particle columns at the wall
      compare_height: true      # Table 6; false compares the front only (and needs t = 0.236 s only)
      height_t_min_T: 0.5
      height_t_max_T: 7.5       # the whole of Table 6 (its last point, T = 7.40, is t = 0.747 s)
      # s; the experiment at t is compared with the simulation at t - start_delay. One delay for
      # every run: the front's best fit on the finest DFSPH run (r = 2.5 mm; 16.6-18.3 ms at
      # every radius). It does not validate on the height series (docs/validation.md); the
      # errors at zero delay are reported beside it (rms_error_zero_delay, height_rms_error_zero_delay).
      start_delay: 0.0177
      best_delay_max: 0.1       # s; front_best_delay is searched in [0, best_delay_max]
  front_csv:
    type: Writer
    inputs: {value: front.front}
    params: {path: "out/dam_break/front.csv"}
  trajectory_csv:
    type: Writer
    inputs: {value: front.trajectory}
    params: {path: "out/dam_break/trajectory.csv"}
  height_csv:
    type: Writer
    inputs: {value: front.height}
    params: {path: "out/dam_break/height.csv"}
  # Not in `outputs`: 165 PLY frames of 9,600 particles; ask for them with --target particles.
  particles:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/dam_break/particles.{frame:04d}.ply"}
outputs: [front_csv, height_csv, trajectory_csv]

# SPlisHSPlasH's dam-break scene (its data/Scenes/DamBreakModel.json) with z up, for
# comparing the solvers' cost (issue 16): a 4 x 1.5 x 3 m tank, a 0.95 m cube of
# 19^3 = 6,859 particles at particle radius 0.025 m (spacing 0.05 m) 5 cm from the
# x = 0 wall, released at t = 0, 2 s simulated; DFSPH at 0.05% mean density
# tolerance with water's viscosity (the SPHSolver's defaults). The finer run
# (r = 0.0125 m, 38^3 = 54,872 particles) overrides the radius:
#
#   spillway run bench/graphs/splishsplash_dam_break.yaml --cache off --report R.json
#   spillway run bench/graphs/splishsplash_dam_break.yaml --cache off --set sim.particle_radius=0.0125
#
# bench/run_splishsplash_scene.sh runs both and prints the cost per particle-step
# against SPlisHSPlasH 2.16's stored figures.
spillway: 1
description: SPlisHSPlasH's DamBreakModel scene, z up (solver cost against SPlisHSPlasH, issue 16).
nodes:
  cube:
    type: Emitter
    params: {kind: block, lower: [0.05, 0.05, 0.0], upper: [1.0, 1.0, 0.95]}
  tank:
    type: Boundary
    params: {shape: box_container, a: [0, 0, 0], b: [4, 1.5, 3]}
  sim:
    type: SPHSolver
    inputs: {emitters: cube.emitters, boundaries: tank.boundaries}
    params:
      particle_radius: 0.025
      density_tolerance: 0.05
      domain_lower: [-0.2, -0.2, -0.2]
      domain_upper: [4.2, 1.7, 3.2]
      duration: 2.0
      fps: 25
outputs: [sim]

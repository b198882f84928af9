# The blended pipe (paper Fig. 7): water leaving a curved pipe continues as the flow of a
# straight pipe around an obstacle, with no simulation of the combined scene. Both pipes
# are simulated once (the scenes of graphs/pipe_curved.yaml and graphs/pipe_obstacle.yaml);
# each gives a particle database from a capture box of the same size (0.1 x 0.2 x 0.2 m):
# A at the curved pipe's end, B just upstream of the obstacle. Blend translates B so the
# boxes coincide, switches every group of A to its most similar group of B (Eq. 1) and
# blends positions over `window` frames; the blended database is sequenced endlessly.
#
# The straight pipe is graphs/pipe_obstacle.yaml mirrored in x (it flows along -x, inlet at
# x = 1.58 m, terminal at x = 0.05 m), because Blend only translates: the curved pipe's
# water leaves along -x, so B's flow must run the same way. Gravity (-z) is unchanged.
spillway: 1
description: Endless flow through a curved pipe blended into a straight pipe with an obstacle (Fig. 7).
frames: 0:99
nodes:
  # --- A: the curved pipe (graphs/pipe_curved.yaml) ---
  curved_inflow:
    type: Emitter
    params: {kind: inflow, shape: disk, center: [0.5, 0.02, 0.0], direction: [0, 1, 0], radius: 0.08, speed: 1.5}
  curved_pipe:
    type: Boundary
    params:
      shape: curved_pipe
      a: [0, 0, 0]
      axis: [0, 0, 1]
      start_direction: [1, 0, 0]
      bend_radius: 0.5
      angle: 90
      radius: 0.1
  curved_cap:   # closes the pipe's start behind the inlet
    type: Boundary
    inputs: {append: curved_pipe.boundaries}
    params: {shape: box, a: [0.36, -0.04, -0.14], b: [0.64, 0, 0.14]}
  curved_sim:
    type: SPHSolver
    inputs: {emitters: curved_inflow.emitters, boundaries: curved_cap.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.8, -0.3, -0.3]
      domain_upper: [0.8, 0.8, 0.3]
      terminal: halfspace
      terminal_point: [-0.02, 0, 0]
      terminal_normal: [-1, 0, 0]
      duration: 10.0
      fps: 30
  curved_capture:   # the pipe's end region (its axis runs along -x at y = 0.5 there)
    type: CaptureBox
    inputs: {frames: curved_sim.frames}
    params: {box_lower: [0.02, 0.4, -0.1], box_upper: [0.12, 0.6, 0.1], n_min: 150, groups: 12, start_time: auto}
  curved_db:
    type: GroupDB
    inputs: {frames: curved_sim.frames, captures: curved_capture.captures, box: curved_capture.box}
  # --- B: the straight pipe with an obstacle (graphs/pipe_obstacle.yaml, mirrored in x) ---
  straight_inflow:
    type: Emitter
    params: {kind: inflow, shape: disk, center: [1.58, 0, 0], direction: [-1, 0, 0], radius: 0.08, speed: 1.5}
  straight_pipe:
    type: Boundary
    params: {shape: pipe, a: [1.6, 0, 0], b: [0, 0, 0], radius: 0.1}
  straight_cap:   # closes the pipe's start behind the inlet
    type: Boundary
    inputs: {append: straight_pipe.boundaries}
    params: {shape: box, a: [1.6, -0.14, -0.14], b: [1.64, 0.14, 0.14]}
  straight_ball:
    type: Boundary
    inputs: {append: straight_cap.boundaries}
    params: {shape: sphere, a: [0.8, 0, 0], radius: 0.04}
  straight_sim:
    type: SPHSolver
    inputs: {emitters: straight_inflow.emitters, boundaries: straight_ball.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.2, -0.3, -0.3]
      domain_upper: [1.8, 0.3, 0.3]
      terminal: halfspace
      terminal_point: [0.05, 0, 0]
      terminal_normal: [-1, 0, 0]
      duration: 10.0
      fps: 30
  straight_capture:   # just upstream of the obstacle (x = 0.8 m)
    type: CaptureBox
    inputs: {frames: straight_sim.frames}
    params: {box_lower: [0.9, -0.1, -0.1], box_upper: [1.0, 0.1, 0.1], n_min: 150, groups: 12, start_time: auto}
  straight_db:
    type: GroupDB
    inputs: {frames: straight_sim.frames, captures: straight_capture.captures, box: straight_capture.box}
  # --- the blend and the endless flow ---
  blend:
    type: Blend
    inputs: {a: curved_db.db, b: straight_db.db}
    params: {window: 3, weight: smooth, path: offset}   # the offset has decayed before the water meets B's ball
  write_db:
    type: Writer
    inputs: {value: blend.db}
    params: {path: out/pipe_blend/database.h5}
  similarity:
    type: Similarity
    inputs: {db: blend.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: blend.db, similarity: similarity.similarity}
    params: {mode: successor, seed: 7}
  endless:
    type: FrameAssembly
    inputs: {db: blend.db, sequence: sequence.sequence}
  write_endless:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/pipe_blend/endless.{frame:04d}.ply"}
  surface:   # the water surface of every endless frame
    type: MarchingCubes
    inputs: {particles: endless.particles}
    params: {kernel_radius: 0.04, voxel_size: 0.01, particle_spacing: 0.02, smoothing: 1}
  write_surface:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/pipe_blend/surface.{frame:04d}.ply"}
  preview:   # PNG pictures of a few endless frames (their surfaces), to look without a 3D package
    type: Preview
    inputs: {mesh: surface.mesh}
    frames: [0, 50, 99]
    params: {fov_degrees: 40}   # camera auto: frames the whole flow
  write_preview:
    type: Writer
    inputs: {value: preview.image}
    params: {path: "out/pipe_blend/preview.{frame:04d}.png"}
  # Seamlessness against the straight pipe's own simulation, downstream of the switch (B translated onto
  # A's box: x_A = x_B + (-0.88, 0.5, 0)), and the depth of blended water inside B's ball, which sits at
  # (0.8, 0, 0) in B's scene, so at (-0.08, 0.5, 0) in the blended one (--target write_quality).
  quality:
    type: SequenceQuality
    inputs: {db: blend.db, sequence: sequence.sequence, frames: straight_sim.frames, reference_db: straight_db.db}
    params:
      frames: 1000
      axis: [-1, 0, 0]
      range: [0.0, 0.75]
      flux_point: [-0.3, 0.5, 0.0]
      flux_normal: [-1, 0, 0]
      solid_spheres: [-0.08, 0.5, 0.0, 0.04]
      source_shift: [-0.88, 0.5, 0.0]
  write_quality:
    type: Writer
    inputs: {value: quality.quality}
    params: {path: out/pipe_blend/quality.csv}
  write_profile:
    type: Writer
    inputs: {value: quality.profile}
    params: {path: out/pipe_blend/profile.csv}
outputs: [write_db, write_endless, write_surface, write_preview]

# Per-frame meshing for the distributed benchmark (bench/run_mpi_bench.sh, docs/distributed.md):
# the river's database (graphs/river.yaml --target write_db writes it) -> Similarity ->
# MarkovSequencer -> FrameAssembly -> MarchingCubes -> Writer, 200 endless frames.
# `cache: {per_frame: memory}` keeps the per-frame stages out of the disk cache, so every
# run recomputes them while the static stages (database, similarity, sequence) come from the
# warm cache of a first, untimed run.
spillway: 1
description: Distributed-run benchmark - the river's surfaces of 200 endless frames from its database.
frames: 0:199
cache: {per_frame: memory}
nodes:
  db:
    type: GroupDB
    params: {file: ../../graphs/out/river/database.h5}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: db.db, similarity: similarity.similarity}
    params: {mode: successor, seed: 7}
  endless:
    type: FrameAssembly
    inputs: {db: db.db, sequence: sequence.sequence}
  surface:
    type: MarchingCubes
    inputs: {particles: endless.particles}
    params: {kernel_radius: 0.04, voxel_size: 0.01, particle_spacing: 0.02, smoothing: 1}
  write_surface:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "../../build/bench-mpi/mesh/surface.{frame:04d}.ply"}
outputs: [write_surface]

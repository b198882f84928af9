# The similarity matrix of a database file, for the distributed benchmark
# (bench/run_mpi_bench.sh) and the large-database study (bench/run_large_db_bench.sh).
# The file is set on the command line: --set db.file=/abs/path/db.h5 (bench/make_synthetic_db
# writes one); --set similarity.method=... chooses the method, --set write.path=... the output.
spillway: 1
description: Similarity matrix of a database file (benchmark).
nodes:
  db:
    type: GroupDB
    params: {file: ../../graphs/out/river/database.h5}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  write:   # D and the correspondences, to compare runs (h5diff); the scripts set the path
    type: Writer
    inputs: {value: similarity.similarity}
    params: {path: ../../build/bench-mpi/similarity.h5}
outputs: [write]

# The engine's own example: test nodes only (from the test plugin), until the physics lands.
spillway: 1
description: A static branch and a per-frame branch, written to CSV per frame and to HDF5 once.
frames: 0:9
nodes:
  base:
    type: test.Constant
    params: {value: 1.5}
  doubled:
    type: test.Scale
    inputs: {in: base.out}
    params: {factor: 2}
  noise:
    type: test.Noise
    params: {count: 100000, seed: 7}
  total:
    type: test.Sum
    inputs: {in: noise.out}
  clock:
    type: test.Ramp
    params: {base: 0, step: 0.5}
  shifted:
    type: test.Add
    inputs: {a: clock.out, b: doubled.out}
  row:
    type: test.ToTable
    inputs: {in: shifted.out}
  write_rows:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/engine/row.{frame:04d}.csv"}
  write_total:
    type: Writer
    inputs: {value: total.out}
    params: {path: out/engine/total.h5}
  unused:
    type: test.Explode
    doc: never built, because no output needs it
outputs: [write_rows, write_total]

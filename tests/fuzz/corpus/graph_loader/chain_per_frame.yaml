spillway: 1
description: a per-frame chain written as CSV
frames: 0:4
nodes:
  clock:
    type: test.Ramp
    params: {base: 1, step: 0.25}
  scaled:
    type: test.Scale
    inputs: {in: clock.out}
    params: {factor: -3, label: "not in the key"}
  row:
    type: test.ToTable
    inputs: {in: scaled.out}
  write:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/row.{frame:04d}.csv", format: csv}
outputs: [write, scaled.out]

# expect 9:3 needs parameter 'path'
spillway: 1
nodes:
  base:
    type: test.Constant
  row:
    type: test.ToTable
    inputs: {in: base.out}
  write:
    type: Writer
    inputs: {value: row.out}
outputs: [write]

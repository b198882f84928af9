# expect 11:41 'yaml' is not one of: auto, csv, json, h5
spillway: 1
nodes:
  base:
    type: test.Constant
  row:
    type: test.ToTable
    inputs: {in: base.out}
  write:
    type: Writer
    params: {path: out/row.csv, format: yaml}
    inputs: {value: row.out}
outputs: [write]

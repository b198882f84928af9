# expect 9:40 'xls' is not one of: auto, csv, json
spillway: 1
nodes:
  base:
    type: test.Constant
  write:
    type: Writer
    inputs: {value: base.out}
    params: {path: out/v.json, format: xls}
outputs: [write]

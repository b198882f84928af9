# expect 7:14 invalid YAML
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1.5}
  doubled: [
    type: test.Scale
outputs: [doubled]

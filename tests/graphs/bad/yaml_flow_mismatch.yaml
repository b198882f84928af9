# expect 5:34 invalid YAML: illegal flow end
spillway: 1
nodes:
  base:
    params: {value: 1, nan: false]
    type: test.Constant
outputs: [base]

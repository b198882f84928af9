# expect 6:13 'params' of node 'base' must be a mapping
spillway: 1
nodes:
  base:
    type: test.Constant
    params: [value, 2]
outputs: [base]

# expect 7:14 unknown parameter 'val\rue' of node 'base'
# and did you mean 'value'?
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {"val\rue": 2}
outputs: [base]

# expect 8:13 'inputs' of node 'scaled' must be a mapping of port: node.port, got a list
spillway: 1
nodes:
  base:
    type: test.Constant
  scaled:
    type: test.Scale
    inputs: [base.out]
outputs: [scaled]

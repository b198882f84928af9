# expect 5:11 'type' of node 'base' must be a node type name, got a list
spillway: 1
nodes:
  base:
    type: [test.Constant]
outputs: [base]

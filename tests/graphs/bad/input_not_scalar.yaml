# expect 8:17 input 'a' of node 'sum' must be 'node.port', got a list
spillway: 1
nodes:
  base:
    type: test.Constant
  sum:
    type: test.Add
    inputs: {a: [base.out, base.out]}
outputs: [sum]

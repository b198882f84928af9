# expect 7:7 a parameter of node 'base' must be named by text, got nothing
spillway: 1
nodes:
  base:
    type: test.Constant
    params:
      ~: 2
outputs: [base]

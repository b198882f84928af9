# expect 6:1 duplicate top-level key 'nodes'
spillway: 1
nodes:
  base:
    type: test.Constant
nodes:
  other:
    type: test.Constant
outputs: [base]

# expect 6:11 unknown node type 'test.Con\0stant' for node 'base'
# and did you mean 'test.Constant'?
spillway: 1
nodes:
  base:
    type: "test.Con\0stant"
outputs: [base]

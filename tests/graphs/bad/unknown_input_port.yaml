# expect 9:14 node 'doubled' (test.Scale) has no input port 'inn'
# and did you mean 'in'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {inn: base.out}
outputs: [doubled]

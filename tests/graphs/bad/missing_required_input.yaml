# expect 6:3 needs input 'in' (scalar)
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    params: {factor: 3}
outputs: [doubled]

# expect 6:3 node 'doubled' has no 'type'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    inputs: {in: base.out}
    params: {factor: 3}
outputs: [doubled]

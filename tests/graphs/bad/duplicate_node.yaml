# expect 9:3 duplicate node key 'base'
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1}
  doubled:
    type: test.Scale
    inputs: {in: base.out}
  base:
    type: test.Constant
    params: {value: 2}
outputs: [doubled]

# expect 8:1 did you mean 'outputs'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
ouputs: [doubled]

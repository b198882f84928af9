# expect 7:11 did you mean 'test.Scale'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scal
    inputs: {in: base.out}
outputs: [doubled]

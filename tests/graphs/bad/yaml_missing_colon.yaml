# expect 7:5 missing ':' after the key in 'type test.Scale'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type test.Scale
    inputs: {in: base.out}
outputs: [doubled]

# expect 10:15 value must be <= 1000, got 5000
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
    params:
      factor: 5000
outputs: [doubled]

# expect 10:14 unknown parameter 'factr'
# and did you mean 'factor'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
    params: {factr: 3}
outputs: [doubled]

# expect 10:1 unknown top-level key 'ouputs'
# and did you mean 'outputs'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
ouputs: [doubled]

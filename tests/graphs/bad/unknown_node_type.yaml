# expect 8:11 did you mean 'test.Scale'?
# and unknown node type 'test.Scal' for node 'doubled'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scal
    inputs: {in: base.out}
outputs: [doubled]

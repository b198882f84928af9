# expect 10:11 output names unknown node 'doubeld'
# and did you mean 'doubled'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
outputs: [doubeld]

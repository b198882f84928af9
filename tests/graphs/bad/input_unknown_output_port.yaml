# expect 9:11 has no output port 'output'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs:
      in: base.output
outputs: [doubled]

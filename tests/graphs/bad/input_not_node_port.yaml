# expect 7:18 must name 'node.port', got 'base'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base}
outputs: [doubled]

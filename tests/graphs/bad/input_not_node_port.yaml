# expect 9:18 must name 'node.port', got 'base'
# and name one of its output ports: 'base.out'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base}
outputs: [doubled]

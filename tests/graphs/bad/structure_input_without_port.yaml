# expect 9:18 must name 'node.port', got 'base'
# and 'base.out'
spillway: 1
nodes:
  base:
    type: test.Constant
  scaled:
    type: test.Scale
    inputs: {in: base}
outputs: [scaled]

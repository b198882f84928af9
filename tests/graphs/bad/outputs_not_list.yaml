# expect 6:10 'outputs' must be a list of 'node' or 'node.port', got a mapping
spillway: 1
nodes:
  base:
    type: test.Constant
outputs: {base: out}

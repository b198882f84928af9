# expect 4:3 'nodes' must be a mapping of node names to nodes, got a list
spillway: 1
nodes:
  - base: {type: test.Constant}
  - doubled: {type: test.Scale, inputs: {in: base.out}}
outputs: [doubled]

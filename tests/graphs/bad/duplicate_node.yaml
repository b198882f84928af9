# expect 10:3 duplicate node 'base' (first defined at duplicate_node.yaml:4:3)
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1}
  doubled:
    type: test.Scale
    inputs: {in: base.out}
  base:
    type: test.Constant
    params: {value: 2}
outputs: [doubled]

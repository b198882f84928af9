# expect 9:21 parameter 'label' of node 'scaled' (test.Scale): expected text, got a mapping
spillway: 1
nodes:
  base:
    type: test.Constant
  scaled:
    type: test.Scale
    inputs: {in: base.out}
    params: {label: {text: hi}}
outputs: [scaled]

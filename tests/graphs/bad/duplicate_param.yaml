# expect 9:7 duplicate parameter 'factor' of node 'doubled' (first defined at duplicate_param.yaml:8:7)
spillway: 1
nodes:
  base: {type: test.Constant}
  doubled:
    type: test.Scale
    params:
      factor: 2
      factor: 3
    inputs: {in: base.out}
outputs: [doubled]

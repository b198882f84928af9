spillway: 1
nodes:
  base: {type: test.Constant, params: {value: 2.5}}
outputs: [base]

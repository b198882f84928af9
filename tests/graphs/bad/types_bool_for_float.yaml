# expect 6:21 expected a number, got 'true'
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: true}
outputs: [base]

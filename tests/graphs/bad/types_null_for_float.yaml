# expect 6:21 expected a number, got nothing
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: ~}
outputs: [base]

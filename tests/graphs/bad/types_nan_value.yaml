# expect 6:21 value must be finite, got .nan
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: .nan}
outputs: [base]

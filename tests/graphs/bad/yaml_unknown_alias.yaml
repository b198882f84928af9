# expect 6:21 the referenced anchor is not defined
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: *nothere}
outputs: [base]

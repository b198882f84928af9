# expect 6:21 number '1e999' is outside the range of a double
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1e999}
outputs: [base]

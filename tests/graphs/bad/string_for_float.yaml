# expect 6:21 expected a number, got 'big'
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: big}
outputs: [base]

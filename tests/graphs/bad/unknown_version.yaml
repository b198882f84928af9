# expect 2:11 unknown schema version 2
spillway: 2
nodes:
  base:
    type: test.Constant
    params: {value: 2}
outputs: [base]

# expect 6:21 in quotes, so it is text
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: "1.5"}
outputs: [base]

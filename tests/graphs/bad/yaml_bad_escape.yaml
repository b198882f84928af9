# expect 5:19 unknown escape character: q
spillway: 1
nodes:
  base:
    type: "test.\qConstant"
outputs: [base]

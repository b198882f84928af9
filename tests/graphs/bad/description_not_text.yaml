# expect 3:14 'description' must be text
spillway: 1
description: [a, list]
nodes:
  base:
    type: test.Constant
outputs: [base]

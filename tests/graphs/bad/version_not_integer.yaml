# expect 2:11 schema version must be an integer, got '1.0'
spillway: 1.0
nodes:
  base:
    type: test.Constant
outputs: [base]

# expect 2:1 schema version must be an integer, got nothing
spillway:
nodes:
  base:
    type: test.Constant
outputs: [base]

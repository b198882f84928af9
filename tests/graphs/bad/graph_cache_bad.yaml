# expect 2:20 'per_frame' must be 'disk' or 'memory'
cache: {per_frame: ram}
spillway: 1
nodes:
  base:
    type: test.Constant
outputs: [base]

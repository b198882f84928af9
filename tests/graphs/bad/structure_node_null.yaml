# expect 4:3 node 'base' must be a mapping with at least a 'type', got nothing
spillway: 1
nodes:
  base:
outputs: [base]

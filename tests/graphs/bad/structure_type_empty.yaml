# expect 4:3 node 'base' has no 'type'
spillway: 1
nodes:
  base:
    type: ""
outputs: [base]

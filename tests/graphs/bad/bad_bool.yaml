# expect 6:19 expected true or false, got 'yes'
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {nan: yes}
outputs: [base]

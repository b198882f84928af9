# expect 4:3 invalid node name 'ba\x1bse'
spillway: 1
nodes:
  "ba\ese":
    type: test.Constant
outputs: [base]

# expect 6:11 output names unknown node 'base.out'
spillway: 1
nodes:
  base:
    type: test.Constant
outputs: [base.out.out]

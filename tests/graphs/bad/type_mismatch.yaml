# expect 9:11 type mismatch: output 'base.out' (test.Constant) is scalar but input 'total.in' (test.Sum) takes array
spillway: 1
nodes:
  base:
    type: test.Constant
  total:
    type: test.Sum
    inputs:
      in: base.out
outputs: [total]

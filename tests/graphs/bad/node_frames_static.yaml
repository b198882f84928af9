# expect 7:5 is computed once, so it cannot select frames
# and remove 'frames:' from 'base'
spillway: 1
nodes:
  base:
    type: test.Constant
    frames: 0:9:2
    params: {value: 1}
outputs: [base]

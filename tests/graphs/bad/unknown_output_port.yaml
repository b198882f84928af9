# expect 9:3 node 'doubled' has no output port 'result'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
outputs:
  - doubled.result

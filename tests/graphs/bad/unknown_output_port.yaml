# expect 10:5 node 'doubled' (test.Scale) has no output port 'result'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
outputs:
  - doubled.result

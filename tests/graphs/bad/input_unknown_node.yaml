# expect 10:11 names unknown node 'bsae'
# and did you mean 'base'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs:
      in: bsae.out
outputs: [doubled]

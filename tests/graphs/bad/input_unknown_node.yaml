# expect 9:11 names unknown node 'bsae'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs:
      in: bsae.out
outputs: [doubled]

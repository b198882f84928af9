# expect 8:10 output names unknown node 'doubeld'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {in: base.out}
outputs: [doubeld]

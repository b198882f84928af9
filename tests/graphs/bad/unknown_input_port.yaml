# expect 7:14 has no input port 'inn'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    inputs: {inn: base.out}
outputs: [doubled]

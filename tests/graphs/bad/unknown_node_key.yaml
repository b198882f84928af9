# expect 8:5 unknown key 'input' in node 'doubled'
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    input: {in: base.out}
outputs: [doubled]

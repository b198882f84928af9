# expect 9:5 unknown key 'input' in node 'doubled'
# and did you mean 'inputs'?
spillway: 1
nodes:
  base:
    type: test.Constant
  doubled:
    type: test.Scale
    input: {in: base.out}
outputs: [doubled]

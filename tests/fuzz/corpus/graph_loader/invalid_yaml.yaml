spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1, nan: false
  doubled:
    type test.Scale
	inputs: [in: base.out

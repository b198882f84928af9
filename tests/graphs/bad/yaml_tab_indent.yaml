# expect 5:1 this line is indented with a tab
spillway: 1
nodes:
  base:
	type: test.Constant
outputs: [base]

# expect 6:19 expected true or false, got a list
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {nan: [true]}
outputs: [base]

#set doubled.factor=4
#set base.value=[1, 2]
#set base.nan=true
#set dubled.factor=1
spillway: 1
nodes:
  base: {type: test.Constant}
  doubled:
    type: test.Scale
    inputs: {in: base.out}
outputs: [doubled]

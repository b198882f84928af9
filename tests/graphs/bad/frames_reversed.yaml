# expect 3:9 ends before it starts
spillway: 1
frames: 9:0
nodes:
  clock:
    type: test.Ramp
outputs: [clock]

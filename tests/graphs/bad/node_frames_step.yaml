# expect 8:13 have a step below 1
# and frames: 0:299:50
spillway: 1
frames: 0:9
nodes:
  clock:
    type: test.Ramp
    frames: 0:9:0
outputs: [clock]

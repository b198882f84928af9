# expect 8:17 are not 'FIRST:LAST:STEP'
# and node 'clock'
spillway: 1
frames: 0:9
nodes:
  clock:
    type: test.Ramp
    frames: [0, 5-9]
outputs: [clock]

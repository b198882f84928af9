# expect 9:18 computed once, but its input 'in' comes from per-frame node 'clock'
spillway: 1
frames: 0:9
nodes:
  clock:
    type: test.Ramp
  held:
    type: test.Hold
    inputs: {in: clock.out}
outputs: [held]

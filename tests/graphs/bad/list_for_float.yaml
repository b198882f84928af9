# expect 8:13 expected a number, got a list
spillway: 1
nodes:
  clock:
    type: test.Ramp
    params:
      base: 0
      step: [0.5, 1]
outputs: [clock]

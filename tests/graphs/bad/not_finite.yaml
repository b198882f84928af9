# expect 7:13 value must be finite, got .inf
spillway: 1
nodes:
  clock:
    type: test.Ramp
    params:
      step: .inf
outputs: [clock]

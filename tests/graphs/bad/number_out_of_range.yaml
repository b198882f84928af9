# expect 8:13 number '1e999' is outside the range of a double
# and number '1e-400' is outside the range of a double
spillway: 1
nodes:
  clock:
    type: test.Ramp
    params:
      step: 1e999
      base: 1e-400
outputs: [clock]

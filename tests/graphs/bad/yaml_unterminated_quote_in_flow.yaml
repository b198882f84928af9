# expect 7:21 invalid YAML: unterminated quote: the opening ' here is never closed
# and (noticed at 9:1: end of map flow not found)
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 'one}
outputs: [base]

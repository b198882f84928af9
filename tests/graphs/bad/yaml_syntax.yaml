# expect 7:12 the '[' here is never closed
spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1.5}
  doubled: [
    type: test.Scale
outputs: [doubled]

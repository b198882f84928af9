# expect 9:22 value must be >= -1000, got -1e+09
spillway: 1
nodes:
  base:
    type: test.Constant
  scaled:
    type: test.Scale
    inputs: {in: base.out}
    params: {factor: -1e9}
outputs: [scaled]

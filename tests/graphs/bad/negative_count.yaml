# expect 6:21 value must be >= 0, got -5
spillway: 1
nodes:
  noise:
    type: test.Noise
    params: {count: -5}
  total:
    type: test.Sum
    inputs: {in: noise.out}
outputs: [total]

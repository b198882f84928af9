# expect 8:13 integer '99999999999999999999999' is too large
spillway: 1
nodes:
  noise:
    type: test.Noise
    params:
      count: 10
      seed: 99999999999999999999999
  total:
    type: test.Sum
    inputs: {in: noise.out}
outputs: [total]

# expect 7:14 expected an integer, got '2.5'
spillway: 1
nodes:
  noise:
    type: test.Noise
    params:
      count: 2.5
      seed: 7
  total:
    type: test.Sum
    inputs: {in: noise.out}
outputs: [total]

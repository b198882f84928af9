# expect 6:21 expected an integer, got '0x10'
spillway: 1
nodes:
  noise:
    type: test.Noise
    params: {count: 0x10}
  total:
    type: test.Sum
    inputs: {in: noise.out}
outputs: [total]

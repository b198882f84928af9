# expect 7:12 must be 'disk' or 'memory'
spillway: 1
nodes:
  noise:
    type: test.Noise
    params: {count: 10}
    cache: ram
  total:
    type: test.Sum
    inputs: {in: noise.out}
outputs: [total]

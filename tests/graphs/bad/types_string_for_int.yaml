# expect 6:21 expected an integer, got 'many'
spillway: 1
nodes:
  noise:
    type: test.Noise
    params: {count: many}
  total:
    type: test.Sum
    inputs: {in: noise.out}
outputs: [total]

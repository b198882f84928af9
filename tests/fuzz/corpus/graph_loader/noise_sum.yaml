# block style, optional input, memory cache, a doc string
spillway: 1
nodes:
  noise:
    type: test.Noise
    params:
      count: 64
      seed: 3
    cache: memory
  total:
    type: test.Sum
    inputs:
      in: noise.out
  plus:
    type: test.Add
    inputs: {a: total.out}
    doc: b is optional
  slow:
    type: test.Sleep
    inputs: {in: plus.out}
    params: {seconds: 0.0, marker: out/started}
outputs:
  - slow

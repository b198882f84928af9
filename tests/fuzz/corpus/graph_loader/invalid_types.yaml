spillway: 1
frames: 3
nodes:
  base:
    type: test.Constant
    params: {value: big, nan: yes}
  noise:
    type: test.Noise
    params: {count: 2.5, seed: -1}
  total:
    type: test.Sum
    inputs: {in: base.out}
  write:
    type: Writer
    inputs: {value: total.out}
    params: {format: yaml}
  odd:
    type: test.Explode
    params: {when: never}
    cache: ram
outputs: [write, nothing.out]

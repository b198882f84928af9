spillway: 1
nodes:
  a: &const {type: test.Constant, params: {value: 1e3}}
  b: *const
  c:
    type: test.Add
    inputs: {a: a.out, b: b.out}
    params: &p {}
outputs: [c.out]

spillway: 1
nodes:
  base: {type: test.Constant}
  sum:
    type: test.Add
    inputs: {a: [base.out], b: base.output, c: base.out}
  sc:
    type: test.Scale
    inputs: {in: bsae.out}
outputs: {sum: out}

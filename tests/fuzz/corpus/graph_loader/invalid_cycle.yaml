spillway: 1
nodes:
  a: {type: test.Scale, inputs: {in: c.out}}
  b: {type: test.Add, inputs: {a: a.out}}
  c: {type: test.Scale, inputs: {in: b.out}}
outputs: [c]

spillway: 2
ouputs: [x]
nodes:
  sim.base:
    type: test.Scal
  doubled:
    typ: test.Scale
    input: {in: base}
  size:
    type: test.FileSize
    params: {file: missing.bin, factr: 1}

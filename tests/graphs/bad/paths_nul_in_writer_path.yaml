# expect 9:20 the path 'out/value\0.h5' holds a NUL character, which no file name can hold
spillway: 1
nodes:
  base:
    type: test.Constant
  write:
    type: Writer
    inputs: {value: base.out}
    params: {path: "out/value\0.h5"}
outputs: [write]

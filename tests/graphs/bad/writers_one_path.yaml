# expect 13:20 node 'first' writes the same file
spillway: 1
nodes:
  base:
    type: test.Constant
  first:
    type: Writer
    inputs: {value: base.out}
    params: {path: out/value.h5}
  second:
    type: Writer
    inputs: {value: base.out}
    params: {path: out/value.h5}
outputs: [first, second]

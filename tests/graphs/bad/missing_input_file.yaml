# expect 6:20 input file 'data/does_not_exist.bin' not found
spillway: 1
nodes:
  size:
    type: test.FileSize
    params: {file: data/does_not_exist.bin}
  doubled:
    type: test.Scale
    inputs: {in: size.out}
outputs: [doubled]

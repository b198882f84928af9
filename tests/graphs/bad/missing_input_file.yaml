# expect 6:15 file
spillway: 1
nodes:
  size:
    type: test.FileSize
    params: {file: data/does_not_exist.bin}
  doubled:
    type: test.Scale
    inputs: {in: size.out}
outputs: [doubled]

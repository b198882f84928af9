# expect 6:20 input file '.' is a folder, not a file
spillway: 1
nodes:
  size:
    type: test.FileSize
    params: {file: .}
outputs: [size]

# expect 6:20 not found: Not a directory
spillway: 1
nodes:
  size:
    type: test.FileSize
    params: {file: paths_input_through_a_file.yaml/data.bin}
outputs: [size]

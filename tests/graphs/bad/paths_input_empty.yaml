# expect 6:20 path must not be empty
spillway: 1
nodes:
  size:
    type: test.FileSize
    params: {file: ""}
outputs: [size]

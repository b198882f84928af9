# expect 6:20 input file '/dev/null' is a device, not a regular file
spillway: 1
nodes:
  size:
    type: test.FileSize
    params: {file: /dev/null}
outputs: [size]

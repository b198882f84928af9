# expect 6:18 cycle in the graph: loop -> loop
spillway: 1
nodes:
  loop:
    type: test.Scale
    inputs: {in: loop.out}
outputs: [loop]

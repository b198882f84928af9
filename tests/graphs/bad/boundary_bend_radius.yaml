# expect 6:47 bend_radius must be larger than the pipe's radius
spillway: 1
nodes:
  pipe:
    type: Boundary
    params: {shape: curved_pipe, radius: 0.2, bend_radius: 0.1}
outputs: [pipe]

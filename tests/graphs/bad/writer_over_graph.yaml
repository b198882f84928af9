# expect 9:20 names the graph file itself
spillway: 1
nodes:
  base:
    type: test.Constant
  write:
    type: Writer
    inputs: {value: base.out}
    params: {path: writer_over_graph.yaml, format: json}
outputs: [write]

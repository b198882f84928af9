# expect 10:20 names the graph file itself
# and writing it would overwrite the graph
spillway: 1
nodes:
  base:
    type: test.Constant
  write:
    type: Writer
    inputs: {value: base.out}
    params: {path: ./paths_writer_absolute_graph.yaml}
outputs: [write]

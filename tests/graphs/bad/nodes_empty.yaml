# expect 3:8 'nodes' is empty
spillway: 1
nodes: {}
outputs: []

# expect 9:1 the graph file holds a second YAML document, starting here with '---'
# and all from here on would be ignored
# and put the second graph in a file of its own
spillway: 1
nodes:
  base:
    type: test.Constant
outputs: [base]
---
spillway: 1
nodes:
  other:
    type: test.Constant
outputs: [other]

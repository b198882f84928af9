# expect 2:1 must be a YAML mapping with keys 'spillway', 'nodes' and 'outputs', got a list
- spillway: 1
- nodes:
    base: {type: test.Constant}

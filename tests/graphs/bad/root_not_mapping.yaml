# expect 2:1 must be a YAML mapping
- spillway: 1
- nodes:
    base: {type: test.Constant}

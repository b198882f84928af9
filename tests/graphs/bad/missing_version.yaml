# expect 2:1 missing schema version
description: forgot the version line
nodes:
  base:
    type: test.Constant
    params: {value: 2}
outputs: [base]

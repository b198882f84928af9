# expect 2:1 missing 'nodes' section
spillway: 1
description: no nodes at all
outputs: [base]

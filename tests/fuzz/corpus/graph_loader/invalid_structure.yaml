- spillway: 1
- nodes: [a, b]
---
spillway: 1.0
description: [not, text]
nodes: {}

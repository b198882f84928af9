# expect 4:3 invalid node name 'sim.base'
spillway: 1
nodes:
  sim.base:
    type: test.Constant
outputs: [sim.base]

# expect 3:9 is not 'FIRST:LAST' or 'FRAME'
spillway: 1
frames: 0-9
nodes:
  clock:
    type: test.Ramp
  row:
    type: test.ToTable
    inputs: {in: clock.out}
outputs: [row]

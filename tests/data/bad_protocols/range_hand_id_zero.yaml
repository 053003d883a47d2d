# expect 6:14: allowed: 1 to 128
name: bad
phases:
  - kind: step
hardware:
  hand: {id: 0}

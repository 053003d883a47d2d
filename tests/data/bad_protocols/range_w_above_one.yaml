# expect 6:10: allowed: 0 to 1
name: bad
phases:
  - kind: step
controllers:
  X: {w: 1.5, F_int: 3}

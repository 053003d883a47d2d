# expect 6:22: F_int is -3
name: bad
phases:
  - kind: step
controllers:
  X: {w: 0.5, F_int: -3}

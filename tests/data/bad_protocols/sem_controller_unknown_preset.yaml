# expect 6:15: allowed: P, C1, C2, C3, C4, C5
name: bad
phases:
  - kind: step
controllers:
  X: {preset: C7}

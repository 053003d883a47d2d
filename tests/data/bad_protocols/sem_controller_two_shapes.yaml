# expect 6:7: allowed: {preset: P|C1..C5}, {w, F_int} or {k}
name: bad
phases:
  - kind: step
controllers:
  C1: {preset: C1, w: 0.5}

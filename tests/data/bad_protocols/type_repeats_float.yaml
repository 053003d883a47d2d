# expect 5:14: allowed: a whole number
name: bad
phases:
  - kind: step
    repeats: 2.5

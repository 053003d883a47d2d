# expect 4:43: hold_s is -1
name: bad
phases:
  - {kind: pseudorandom, seed: 4, hold_s: -1}

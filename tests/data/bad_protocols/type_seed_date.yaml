# expect 5:11: seed is a date
name: bad
phases:
  - kind: pseudorandom
    seed: 2020-01-01

# expect 4:66: exceeds the 21 distinct levels
name: bad
phases:
  - {kind: pseudorandom, seed: 1, q_min: 100, q_max: 120, count: 44}

# expect 4:55: is not below q_max
name: bad
phases:
  - {kind: pseudorandom, seed: 1, q_min: 9000, q_max: 9000}

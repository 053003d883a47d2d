# expect 4:42: allowed: 0 to 19000
name: bad
phases:
  - {kind: pseudorandom, seed: 1, q_max: 25000}

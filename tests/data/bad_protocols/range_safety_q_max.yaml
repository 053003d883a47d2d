# expect 6:10: allowed: 0 to 19000
name: bad
phases:
  - kind: step
safety:
  q_max: 20000

# expect 6:12: f_max_n is -5
name: bad
phases:
  - kind: step
safety:
  f_max_n: -5

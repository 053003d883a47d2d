# expect 8:3: duplicate key 'q_max'
name: bad
phases:
  - kind: step
safety:
  q_max: 19000
  f_max_n: 40
  q_max: 15000

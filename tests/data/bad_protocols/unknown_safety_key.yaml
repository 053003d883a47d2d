# expect 6:3: unknown key 'q_maximum'
name: bad
phases:
  - kind: step
safety:
  q_maximum: 19000

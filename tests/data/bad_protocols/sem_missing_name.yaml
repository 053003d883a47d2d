# expect 2:1: lacks the key 'name'
phases:
  - kind: step

# expect 3:1: duplicate key 'name'
name: bad
name: worse
phases:
  - kind: step

# expect 2:7: name is an integer
name: 12
phases:
  - kind: step

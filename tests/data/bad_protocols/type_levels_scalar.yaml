# expect 5:13: levels is an integer
name: bad
phases:
  - kind: step
    levels: 8000

# expect 5:20: allowed: 0 to 19000
name: bad
phases:
  - kind: step
    levels: [8000, 19500]

# expect 5:14: allowed: 0 to 19000
name: bad
phases:
  - kind: step
    levels: [-5, 8000]

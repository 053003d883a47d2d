# expect 2:7: allowed: text matching
name: My Study
phases:
  - kind: step

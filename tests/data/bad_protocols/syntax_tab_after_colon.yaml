# expect 2:6: never tabs
name:	bad
phases:
  - kind: step

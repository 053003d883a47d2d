# expect 5:1: unknown key 'phase'
name: bad
phases:
  - kind: step
phase: step

# expect 5:5: named 'step' like phases[0]
name: bad
phases:
  - kind: step
  - kind: step

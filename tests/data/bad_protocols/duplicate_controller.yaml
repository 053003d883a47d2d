# expect 7:3: duplicate key 'C1'
name: bad
phases:
  - kind: step
controllers:
  C1: {preset: C1}
  C1: {preset: C2}

# expect 5:14: controllers is a list
name: bad
phases:
  - kind: step
controllers: [C1, C2]

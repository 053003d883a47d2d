# expect 5:14: controllers is empty
name: bad
phases:
  - kind: step
controllers: {}

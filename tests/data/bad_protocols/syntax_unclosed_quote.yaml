# expect 5:1: end of stream
name: "bad
phases:
  - kind: step

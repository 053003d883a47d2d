# expect 5:13: hold_s is 0
name: bad
phases:
  - kind: step
    hold_s: 0

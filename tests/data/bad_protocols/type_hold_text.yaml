# expect 5:13: hold_s is a string
name: bad
phases:
  - kind: step
    hold_s: three

# expect 5:10: not a finite number
name: bad
phases:
  - kind: step
delay_s: .nan

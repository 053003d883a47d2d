# expect 6:4: expected <block end>
name: bad
phases:
  - kind: step
    levels: [1]
   hold_s: 3

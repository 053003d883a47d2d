# expect 6:5: duplicate key 'hold_s'
name: bad
phases:
  - kind: step
    hold_s: 3
    hold_s: 4

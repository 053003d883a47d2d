# expect 5:5: unknown key 'hold' in phases[0]
name: bad
phases:
  - kind: step
    hold: 3

# expect 5:5: unknown key 'range' in phases[0]
name: bad
phases:
  - kind: delay_preference
    range: [0, 1]

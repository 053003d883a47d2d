# expect 5:5: unknown key 'blocks'
name: bad
phases:
  - kind: user_study
    blocks: 3

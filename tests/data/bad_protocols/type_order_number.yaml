# expect 4:31: allowed: blocks, shuffled, fixed
name: bad
phases:
  - {kind: user_study, order: 3}

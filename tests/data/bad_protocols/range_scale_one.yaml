# expect 4:31: allowed: 2 to 11
name: bad
phases:
  - {kind: user_study, scale: 1}

# expect 4:37: repetitions is 0
name: bad
phases:
  - {kind: user_study, repetitions: 0}

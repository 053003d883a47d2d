# expect 6:23: 'C9', which is not defined
name: bad
controllers: {C1: {preset: C1}}
phases:
  - kind: user_study
    controllers: [C1, C9]

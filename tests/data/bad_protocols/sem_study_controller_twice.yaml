# expect 5:27: listed twice
name: bad
phases:
  - kind: user_study
    controllers: [C1, C2, C1]

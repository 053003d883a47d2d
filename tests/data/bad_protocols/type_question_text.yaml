# expect 6:9: questions[0] is a string
name: bad
phases:
  - kind: user_study
    questions:
      - How was it?

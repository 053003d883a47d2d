# expect 7:14: question id 'Q1' is used twice
name: bad
phases:
  - kind: user_study
    questions:
      - {id: Q1, text: a, low: l, high: h}
      - {id: Q1, text: b, low: l, high: h}

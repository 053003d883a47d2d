# expect 6:44: unknown key 'label' in phases[0].questions[0]
name: bad
phases:
  - kind: user_study
    questions:
      - {id: Q1, text: t, low: l, high: h, label: x}

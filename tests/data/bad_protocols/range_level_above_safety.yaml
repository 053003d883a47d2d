# expect 6:20: above safety.q_max
name: bad
safety: {q_max: 15000}
phases:
  - kind: step
    levels: [8000, 16000]

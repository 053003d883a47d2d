# expect 6:14: above safety.q_max
name: bad
safety: {q_max: 12000}
phases:
  - kind: calibrate_q0
    q_limit: 15000

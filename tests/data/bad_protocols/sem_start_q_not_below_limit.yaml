# expect 4:50: is not above start_q
name: bad
phases:
  - {kind: calibrate_q0, start_q: 9000, q_limit: 8000}

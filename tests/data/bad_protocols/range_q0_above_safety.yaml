# expect 7:33: above safety.q_max
name: bad
phases:
  - kind: step
safety: {q_max: 11000}
calibration:
  q0_by_hand_size: {1: 8500, 2: 12000}

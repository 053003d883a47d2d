# expect 6:24: allowed: 0 to 19000
name: bad
phases:
  - kind: step
calibration:
  q0_by_hand_size: {1: 25000}

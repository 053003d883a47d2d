# expect 6:14: allowed: exactly 3
name: bad
phases:
  - kind: step
calibration:
  force_map: [0.02, -2.86, 157.2, 1]

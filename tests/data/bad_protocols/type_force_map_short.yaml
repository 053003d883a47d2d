# expect 6:14: allowed: at least 3
name: bad
phases:
  - kind: step
calibration:
  force_map: [0.02, -2.86]

# expect 6:14: force_map is not increasing
name: bad
phases:
  - kind: step
calibration:
  force_map: [0.02, -5.0, 10.0]

# expect 6:16: fsr.cubic is not increasing
name: bad
phases:
  - kind: step
calibration:
  fsr: {cubic: [0, 0, -0.049]}

# expect 6:3: unknown key 'threshold'
name: bad
phases:
  - kind: step
calibration:
  threshold: 0.1

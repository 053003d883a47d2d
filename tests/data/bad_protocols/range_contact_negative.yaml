# expect 6:24: contact_threshold_n is -0.1
name: bad
phases:
  - kind: step
calibration:
  contact_threshold_n: -0.1

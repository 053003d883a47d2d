# expect 7:12: it turns at F_h
name: bad
phases:
  - kind: step
calibration:
  fsr:
    cubic: [-1.0e-6, 0, 0.049]

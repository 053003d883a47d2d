# expect 7:5: unknown key 'rm' in calibration.fsr
name: bad
phases:
  - kind: step
calibration:
  fsr:
    rm: 3300

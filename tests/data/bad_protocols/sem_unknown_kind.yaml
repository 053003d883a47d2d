# expect 4:11: allowed: calibrate_q0, step
name: bad
phases:
  - kind: squeeze

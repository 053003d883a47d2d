# expect 5:5: unknown key 'step' in phases[0]
name: bad
phases:
  - kind: calibrate_q0
    step: 100

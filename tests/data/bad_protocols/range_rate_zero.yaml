# expect 5:10: allowed: 1 to 5000
name: bad
phases:
  - kind: step
rate_hz: 0

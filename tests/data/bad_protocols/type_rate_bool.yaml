# expect 5:10: rate_hz is a boolean
name: bad
phases:
  - kind: step
rate_hz: yes

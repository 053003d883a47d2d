# expect 6:15: allowed: more than 0
name: bad
phases:
  - kind: step
safety:
  f_h_trip_n: 0

# expect 4:51: start_s 0.8 is outside
name: bad
phases:
  - {kind: delay_preference, max_s: 0.5, start_s: 0.8}

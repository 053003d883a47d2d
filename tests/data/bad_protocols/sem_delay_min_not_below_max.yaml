# expect 4:49: is not above min_s
name: bad
phases:
  - {kind: delay_preference, min_s: 0.3, max_s: 0.2}

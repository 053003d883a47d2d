# expect 4:5: lacks the key 'kind'
name: bad
phases:
  - hold_s: 3

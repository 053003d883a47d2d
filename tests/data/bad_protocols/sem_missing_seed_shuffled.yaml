# expect 5:12: order: shuffled but no seed
name: bad
phases:
  - kind: user_study
    order: shuffled

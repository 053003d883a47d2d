# expect 4:5: has no seed
name: bad
phases:
  - kind: pseudorandom
    count: 44

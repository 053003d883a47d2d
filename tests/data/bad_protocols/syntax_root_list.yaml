# expect 2:1: allowed: a mapping
- kind: step
- kind: pseudorandom

# expect 4:35: unknown key 'n' in phases[0]
name: bad
phases:
  - {kind: pseudorandom, seed: 1, n: 44}

# expect 4:32: seed is a string
name: bad
phases:
  - {kind: pseudorandom, seed: "44"}

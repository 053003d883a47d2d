# expect 3:14: refers to itself
name: bad
description: &d [*d]
phases:
  - kind: step

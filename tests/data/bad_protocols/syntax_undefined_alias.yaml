# expect 3:14: undefined alias
name: bad
description: *nowhere
phases:
  - kind: step

# expect 3:17: not UTF-8
name: bad
description: café
phases:
  - kind: step

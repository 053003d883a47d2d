# expect 4:3: phases is a mapping
name: bad
phases:
  kind: step

# expect 6:3: unknown key 'arm'
name: bad
phases:
  - kind: step
hardware:
  arm: {url: x}

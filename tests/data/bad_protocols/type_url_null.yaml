# expect 7:9: url is empty
name: bad
phases:
  - kind: step
hardware:
  hand:
    url: 
  sensors: {url: fsrsim://rig}

# expect 6:30: unknown key 'port' in hardware.hand
name: bad
phases:
  - kind: step
hardware:
  hand: {url: "qbsim://rig", port: 3}

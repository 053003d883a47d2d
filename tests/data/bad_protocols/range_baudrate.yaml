# expect 6:20: allowed: 2000000, 460800
name: bad
phases:
  - kind: step
hardware:
  hand: {baudrate: 9600}

# expect 7:5: unknown key 'rate' in hardware.sensors
name: bad
phases:
  - kind: step
hardware:
  sensors:
    rate: 100

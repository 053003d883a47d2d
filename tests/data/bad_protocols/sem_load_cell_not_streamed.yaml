# expect 7:26: is not streamed
name: bad
hardware:
  sensors: {channels: 3}
phases:
  - kind: fsr_calibration
    load_cell: {channel: 3}

# expect 5:26: is an FSR
name: bad
phases:
  - kind: fsr_calibration
    load_cell: {channel: 1}

# expect 5:26: is not streamed
name: bad
phases:
  - kind: fsr_calibration
    load_cell: {channel: 3}

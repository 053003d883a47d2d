# expect 6:16: needs exactly one source
name: bad
hardware: {sensors: {channels: 4}}
phases:
  - kind: fsr_calibration
    load_cell: {channel: 3, file: palm.csv}

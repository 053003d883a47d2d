# expect 7:7: unknown key 'scale' in phases[0].load_cell
name: bad
phases:
  - kind: fsr_calibration
    load_cell:
      channel: 3
      scale: 2
hardware:
  sensors: {channels: 4}

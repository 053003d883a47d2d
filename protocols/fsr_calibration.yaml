# FSR calibration (thesis 2.2.1): a subject grasps and releases the sensorized palm again and
# again while FSR1, FSR2 and the load cell are recorded together; `handshake calibrate` then
# fits the cubic through the origin (2.6) from FSR1 + FSR2 to the load-cell force.
# The thesis recorded six runs (three subjects). The hand stays open throughout.
# The load cell is the sensor board's fourth analog channel, so the rig's board streams 4
# (rigs/sim.yaml: devices.sensors.settings.channels).

name: fsr_calibration
description: Record FSRs and the load cell together, six runs of 20 s.

phases:
  - kind: fsr_calibration
    runs: 6
    duration_s: 20
    load_cell:
      channel: 3              # 0-based: 0..2 are FSR1..FSR3
      newton_per_count: 0.1   # load-cell scale, N per ADC count
      # Or, when the load cell is logged by another instrument, instead of channel:
      #   file: palm_runs.csv
      #   column: load_cell_N

# A rig with the SoftHand and an HX711 load cell on an Arduino instead of the FSR board
# (docs/devices.md). As written it is the simulated rig: both ports are emulators, so
#
#     handshake dry-run user_study --rig examples/loadcell_board/rig.yaml
#
# runs the user study on the SoftHand emulator and the load-cell board's own emulator. On the
# real rig, put the by-id paths of your devices in `port:` (`handshake ports` lists them).

name: loadcell-sim
description: Emulated SoftHand and an HX711 load-cell board (one channel, newtons).

devices:
  hand:
    driver: softhand
    port: "qbsim://rig"              # a real rig: /dev/serial/by-id/usb-qbrobotics_...
    settings: {id: 1, baudrate: 2000000, timeout_s: 0.05, retries: 2}
  sensors:
    driver: loadcell_board           # the handshake-loadcell-board package's kind
    port: "loadcellsim://rig"        # a real rig: /dev/serial/by-id/usb-Arduino_..._Uno_...
    settings: {baudrate: 115200, rate_hz: 80}

calibration:
  contact_threshold_n: 0.1           # Contact = 1 when the cell reads >= 0.1 N
  sensor_model:                      # the board reports newtons; the rig only corrects them
    tare_n: 0.0                      # the cell's reading at rest, subtracted
    scale: 1.0                       # the gain a calibration with known weights found
    source: {reference: "the sketch's factory scale (COUNTS_PER_N for a 50 kg, 2 mV/V cell)"}
  force_map:                         # q_ref - q0 = a3 F^3 + a2 F^2 + a1 F (4.6)
    coefficients: [0.02, -2.86, 157.2]
    source: {reference: "the thesis's force map, eq. (4.6)"}
  q0_by_hand_size:                   # q0 (ticks) for each hand-size code
    table: {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000}
    source: {reference: "the thesis's q0 table (ch. 6)"}

safety: {}
history: []

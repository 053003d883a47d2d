# The simulated rig: the devices, calibration and safety bounds every dry run uses unless
# --rig (or HANDSHAKE_RIG) names another profile (docs/rig.md). The calibration is the
# thesis's; a lab's own rig profile (`handshake rig init`) keeps its fits here, with where
# each came from, and `handshake calibrate ... --rig FILE` replaces them.

name: sim
description: Emulated SoftHand and FSR board (with the palm load cell on channel 3).

devices:
  hand:
    driver: softhand
    port: "qbsim://rig"              # a real rig: /dev/serial/by-id/usb-qbrobotics_...
    settings: {id: 1, baudrate: 2000000, timeout_s: 0.05, retries: 2}
  sensors:
    driver: fsr_board
    port: "fsrsim://rig"             # a real rig: /dev/serial/by-id/usb-Arduino_...
    # FSR1..FSR3, and the load cell fsr_calibration reads on the fourth channel
    settings: {baudrate: 115200, rate_hz: 100, channels: 4}

calibration:
  contact_threshold_n: 0.1           # Contact = 1 when any FSR reads >= 0.1 N (2.1)
  sensor_model:                      # the FSR chain: F_h from FSR1 + FSR2 in gram-force
    rm_ohm: 3300                     # divider resistor of each FSR
    noise_counts: 3                  # ADC counts at or below this read as 0
    cubic: [2.86e-9, -1.85e-5, 0.049]
    source: {reference: "the thesis's FSR fit, eq. (2.6)"}
  force_map:                         # q_ref - q0 = a3 F^3 + a2 F^2 + a1 F (4.6)
    coefficients: [0.02, -2.86, 157.2]
    source: {reference: "the thesis's force map, eq. (4.6)"}
  q0_by_hand_size:                   # q0 (ticks) for each hand-size code
    table: {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000}
    source: {reference: "the thesis's q0 table (ch. 6)"}

# Bounds that may only tighten a protocol's safety: (a looser one is refused). The
# simulated rig adds none, so each protocol's own bounds hold.
safety: {}

# Earlier fits, newest last, each with its source (calibrate --rig moves the replaced fit here).
history: []

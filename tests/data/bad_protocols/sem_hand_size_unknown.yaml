# expect 4:54: hand size 7 is not in
name: bad
phases:
  - {kind: calibrate_q0, mode: hand_size, hand_size: 7}

# expect 6:39: duplicate key '2'
name: bad
phases:
  - kind: step
calibration:
  q0_by_hand_size: {1: 8500, 2: 9000, 2: 9500}

# expect 6:21: key 'small' in calibration.q0_by_hand_size
name: bad
phases:
  - kind: step
calibration:
  q0_by_hand_size: {small: 8500}

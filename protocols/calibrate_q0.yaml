# Calibrate q0 on its own (thesis 6.1): the closure at which the robot hand just begins to
# apply force on this participant's hand. The value is kept per participant and reused by
# later phases and sessions (sessions/<participant>/q0.json).
#
#   handshake run protocols/calibrate_q0.yaml --participant P01
#
# Keys left out take the thesis defaults (see protocols/user_study.yaml for all of them).

name: calibrate_q0
description: Find the participant's q0 by jogging the hand closed and confirming.

safety:
  q_max: 19000
  f_max_n: 40

phases:
  - kind: calibrate_q0
    # manual: ']' / '[' close / open by coarse_step, '}' / '{' by fine_step, 'c' confirms.
    # auto:   close at auto_speed_ticks_per_s from start_q until Contact = 1.
    # hand_size: q0 = calibration.q0_by_hand_size[hand_size] (ask the operator if null).
    mode: manual
    coarse_step: 500
    fine_step: 100
    auto_speed_ticks_per_s: 1000
    start_q: 0
    q_limit: 15000      # never close beyond this while searching

# The user study of the thesis (ch. 6): calibrate q0, then 15 trials -- the five controllers
# C1..C5, three times each, in three shuffled blocks of five, seeded per participant.
# In each trial the participant shakes hands as often as they like; the operator ends the
# trial (or a limit does), then the participant answers five 7-point Likert questions.
#
#   handshake validate protocols/user_study.yaml      # check it (no port is opened)
#   handshake dry-run  protocols/user_study.yaml      # simulated rig and participant
#   handshake run      protocols/user_study.yaml --participant P01 --rig lab.yaml  # the real rig
#
# The rig's devices and calibration (the FSR cubic, the force map, q0 by hand size) are not
# here: they are the rig profile's (rigs/sim.yaml for dry runs; docs/rig.md).
# Every key below except name and phases may be left out: the defaults are the thesis's.
# `handshake schema` prints the full format for editors.

name: user_study
description: >-
  Calibrate q0, then 5 controllers x 3 repetitions in shuffled blocks, five Likert questions
  after every trial (Vigni et al., RA-L 2019).

rate_hz: 100          # control loop and logging rate (the thesis sampled at 100 Hz)
delay_s: 0.12         # sensorimotor delay tau applied to F_h before the controller (4.3.3)

safety:
  q_max: 19000                  # closure ceiling in ticks (never above the device's own limit)
  f_max_n: 40                   # participant ceiling: q_ref <= q0 + force_map(f_max_n)
  rate_limit_ticks_per_s: 20000 # slew limit on q_ref
  f_h_trip_n: 80                # F_h above this opens the hand and aborts
  current_trip_ma: 740          # motor current above this opens the hand and aborts
  sensor_watchdog_s: 0.25       # no sensor frame for this long opens the hand (25 frames at 100 Hz)

controllers:                    # the five of chapter 5; custom ones are {w: .., F_int: ..}
  C1: {preset: C1}              # robot follower:      F_r = F_h
  C2: {preset: C2}              # low open loop:       F_r = 17.4 N
  C3: {preset: C3}              # high open loop:      F_r = 34.2 N
  C4: {preset: C4}              # combined low:        F_r = (17.4 + F_h) / 2
  C5: {preset: C5}              # combined high:       F_r = (34.2 + F_h) / 2

phases:
  # 1. q0: the operator closes the hand in coarse steps, then fine ones, until it just
  #    touches the participant's hand, and confirms. (mode: auto closes slowly until contact;
  #    mode: hand_size looks q0 up in calibration.q0_by_hand_size.)
  - kind: calibrate_q0
    mode: manual
    coarse_step: 500
    fine_step: 100
    q_limit: 15000              # the search never closes beyond this

  # 2. The study. order: blocks = each repetition is a shuffled block of the five.
  #    seed: null derives each participant's order from their id (recorded in the session);
  #    an integer makes it derive from that base seed instead.
  - kind: user_study
    controllers: [C1, C2, C3, C4, C5]
    repetitions: 3
    order: blocks
    seed: null
    max_trial_s: 120            # a trial ends at the latest after two minutes ...
    max_handshakes: 30          # ... or after 30 handshakes
    scale: 7                    # answers 1..7
    questions:
      - {id: Q1, text: "Quality of the handshake", low: "very poor", high: "very good"}
      - {id: Q2, text: "Human-likeness of the handshake", low: "very robot-like", high: "very human-like"}
      - {id: Q3, text: "Responsiveness of the robot", low: "not responsive at all", high: "very responsive"}
      - {id: Q4, text: "Who was the leader", low: "I was the leader", high: "the robot was the leader"}
      - {id: Q5, text: "Personality of the robot", low: "shy, hesitant, introvert", high: "confident, secure, extrovert"}

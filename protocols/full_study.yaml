# The whole study as the thesis ran it: calibrate q0; the step trials (4.2) and the
# pseudorandom trials (4.3) that the force map was fitted from; the delay preference (4.3.3);
# then the user study of chapter 6 (5 controllers x 3 repetitions, five questions each).
#
#   handshake dry-run protocols/full_study.yaml
#
# The rig's devices and calibration are the rig profile's (rigs/sim.yaml; docs/rig.md).
# Every key below except name and phases may be left out: the defaults are the thesis's.

name: full_study
description: >-
  q0, 5 step trials, 5 pseudorandom trials, delay preference, then the user study
  (Vigni et al., RA-L 2019).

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

  # 2. Step trials: 8000 then 15000 ticks, 3 s each, five times.
  - kind: step
    levels: [8000, 15000]
    hold_s: 3.0
    repeats: 5
    rest_s: 1.0

  # 3. Pseudorandom trials: 44 distinct levels, the same seeded order for everybody.
  - kind: pseudorandom
    count: 44
    q_min: 6000                 # see protocols/pseudorandom.yaml for the range
    q_max: 15000
    hold_s: 3.0
    repeats: 5
    seed: 44
    rest_s: 1.0

  # 4. Delay preference with the follower: the participant's preferred delay is recorded.
  - kind: delay_preference
    controller: C1
    min_s: 0.0
    max_s: 0.5
    step_s: 0.01
    start_s: 0.0

  # 5. The study. order: blocks = each repetition is a shuffled block of the five.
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

# Example protocol of the handshake-force-matching plug-in (pip install -e examples/force_matching).
# First q0, then a grip-force matching task, then a short user study comparing the follower (C1)
# with the plug-in's lead-then-follow controller.
name: force_matching
description: Grip-force matching, then C1 against lead-then-follow (example plug-in)

controllers:
  C1: {preset: C1}
  LF: {type: lead_then_follow, F_int: 17.4, t_switch_s: 1.0}

phases:
  - kind: calibrate_q0
    mode: auto
  - kind: force_matching
    targets_n: [5, 10, 15, 20]
    hold_s: 2.0
    tolerance_n: 1.5
    timeout_s: 12
    repeats: 2
    seed: 11
  - kind: user_study
    controllers: [C1, LF]
    repetitions: 2
    order: blocks
    max_trial_s: 60

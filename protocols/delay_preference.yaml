# Delay preference (thesis 4.3.3): with the follower C1 running, the participant moves the
# sensor delay live ('+'/'-' by step_s) while shaking hands and settles on the most
# comfortable value; the operator confirms it and the choice is recorded. The thesis used
# the mean of the preferred delays, 120 ms, for every controller.
# Needs the participant's q0 (run calibrate_q0.yaml first, or use full_study.yaml).

name: delay_preference
description: C1 with a live-adjustable delay; the participant's preferred delay is recorded.

delay_s: 0.12           # the delay of the other phases; this phase sets its own live

controllers:
  C1: {preset: C1}      # robot follower, F_r = F_h

phases:
  - kind: delay_preference
    controller: C1
    min_s: 0.0          # the slider's range, seconds
    max_s: 0.5
    step_s: 0.01        # one key press
    start_s: 0.0
    max_duration_s: 300 # the phase ends at the latest after five minutes

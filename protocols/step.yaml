# Step trials (thesis 4.2): q_ref = 8000 for 3 s, then 15000 for 3 s, five trials per
# participant; the hand is open (q_ref = 0) for rest_s before and after each trial.
# The participant is told to squeeze back with the force they feel.

name: step
description: Open-loop steps 8000 -> 15000 ticks, 3 s each, 5 repeats.

rate_hz: 100

safety:
  q_max: 19000          # every level must be at or below this

phases:
  - kind: step
    levels: [8000, 15000]   # ticks, held in this order
    hold_s: 3.0             # seconds per level
    repeats: 5              # trials
    rest_s: 1.0             # open hand before and after each trial

# Pseudorandom trials (thesis 4.3): 44 distinct references in the admissible range, in the
# order a fixed seed gives -- the same for every participant -- each held 3 s (2 min 12 s),
# five trials per participant. The levels are written into the session before trial 1.

name: pseudorandom
description: 44 distinct seeded levels in 4000..17000 ticks, 3 s each, 5 repeats.

rate_hz: 100

safety:
  q_max: 19000          # q_max of the phase must be at or below this

phases:
  - kind: pseudorandom
    count: 44           # distinct levels, no repeats within a trial
    q_min: 6000         # admissible range, ticks: from below the smallest q0 (8500) to the
                        # step trial's top; much past q0 + 3500 the FSRs saturate (~60 N)
    q_max: 15000
    hold_s: 3.0
    repeats: 5
    seed: 44            # required: it fixes the order for everybody
    rest_s: 1.0

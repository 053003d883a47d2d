# The simulated participant population: every parameter the dry runs, `handshake study power` and
# bench/population.py draw simulated participants from. docs/simulation.md justifies each
# default against the thesis and says what the model is not (a behavioural caricature fitted
# to one thesis's summary statistics, not a model of human motor control).
#
# Distributions: {mean, sd} is a normal, {median, sigma} a log-normal (sigma of the log),
# {low, high} a uniform; min/max clip. An attribute listed under `stratified` is drawn by
# quantile from a low-discrepancy sequence over the participant's number (the digits that end
# the id: P01, P02, ...), so any run of consecutively numbered participants is a balanced
# sample of the population, as a lab that recruits across strengths gets; ids without a
# number are drawn at random. That holds for dry runs (one representative cohort);
# `handshake study power` draws every attribute independently (--draws), since balanced
# samples understate how much real studies differ (docs/simulation.md).

stratified: [force_scale, follow_weight, handshake_mean_s, handshakes_per_trial, likert_bias,
             preferred_delay_s]

hand:
  q0_by_hand_size: {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000}  # ticks (4.3)
  hand_size_weights: [1, 2, 3, 2, 1]                                  # sizes 1..5

grip:
  # squeeze target in a handshake: force_scale * (w_h * F_felt + (1 - w_h) * F_int_h)
  force_scale: {median: 1.15, sigma: 0.8, min: 0.25, max: 4.0}  # personal strength
  F_int_n: 20.0               # intrinsic grip at force_scale 1 (N)
  grip_cv: 0.25               # F_int_h from one handshake to the next
  follow_weight: {mean: 0.7, sd: 0.15, min: 0.2, max: 0.95,     # w_h: how much they follow
                  correlation_with_force_scale: 0.9}             # the strong follow more
  anticipation: {mean: 0.9, sd: 0.05, min: 0.7, max: 1.0}       # expect the last handshake's force
  max_grip_n: {per_scale: 55.0, exponent: 0.5, min: 35.0, max: 80.0}  # comfortable maximum
  knee: 0.75                  # the grip saturates softly above knee * max_grip_n
  mirror_gain: {mean: 0.78, sd: 0.05, min: 0.6, max: 1.0}       # step/pseudorandom squeeze-back
  mirror_max_n: 48.0          # nobody squeezes back harder when told to mirror ...
  mirror_knee: 0.85           # ... saturating softly above 0.85 * 48 N
  reaction_s: {low: 0.2, high: 0.4}                             # tactile reaction (4.3.3)
  grip_tau_s: {mean: 0.2, sd: 0.05, min: 0.08, max: 0.4}

fluctuation:
  tremor_rel: {mean: 0.06, sd: 0.015, min: 0.02, max: 0.1}     # fast, relative SD
  tremor_tau_s: 0.08
  drift_rel: {mean: 0.3, sd: 0.05, min: 0.15, max: 0.45}       # slow wander, relative SD
  drift_tau_s: 0.4
  fatigue_per_min: {mean: 0.02, sd: 0.01, min: 0.0, max: 0.05} # grip lost per minute gripped
  fatigue_floor: 0.7

rhythm:
  handshake_mean_s: {median: 2.15, sigma: 0.15, min: 1.2, max: 6.0}
  handshake_cv: 0.25          # single handshakes around the participant's mean
  gap_mean_s: {mean: 1.5, sd: 0.4, min: 0.6, max: 3.0}         # hand out between handshakes
  gap_cv: 0.3
  handshakes_per_trial: {mean: 8.0, sd: 1.0, min: 4.0, max: 13.0}
  per_trial_sd: 1.5           # planned handshakes from one trial to the next

delay:
  preferred_delay_s: {mean: 0.13, sd: 0.035, min: 0.03, max: 0.3}  # chosen: 120 ms (4.3.3)
  delay_jnd_s: {low: 0.01, high: 0.02}
  delay_judge_s: 0.8          # handshake time a delay must be felt before judging it

palm:
  fsr1_share: {mean: 0.55, sd: 0.05, min: 0.35, max: 0.75}
  fsr3_share: {low: 0.1, high: 0.3}
  grasp_range_n: [3.0, 45.0]  # FSR calibration grasp levels

likert:
  # The population's mean answer per controller, Q1..Q5 (the observed means, after rounding
  # to 1..7). Thesis (6.1.2): Q1 C2 3.98, C4 5.11; Q2 C2 3.62, C4 4.93; Q3 C2 3.36, C4 5.18,
  # C5 4.76; Q5 C2 3.09, C3 4.98; Q4 towards "I was the leader", no difference. The rest
  # are placed between so no further difference stands out.
  means:
    C1: [4.5, 4.4, 4.4, 3.1, 3.7]
    C2: [3.98, 3.62, 3.36, 3.1, 3.09]
    C3: [4.4, 4.0, 4.1, 3.1, 4.98]
    C4: [5.11, 4.93, 5.18, 3.1, 4.1]
    C5: [4.8, 4.5, 4.76, 3.1, 4.4]
    P: [4.2, 4.0, 4.3, 3.1, 3.9]
  bias_sd: 0.6                # a participant's leniency on every question
  question_sd: 0.3            # ... and on each question
  taste_sd: 0.45              # lasting liking of one controller on one question
  noise_sd: 0.7               # one answer
  discrimination: {mean: 1.0, sd: 0.2, min: 0.4, max: 1.6}  # how far controllers feel apart

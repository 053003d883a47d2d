# expect 6:20: unknown key 'gain' in controllers.C1
name: bad
phases:
  - kind: step
controllers:
  C1: {preset: C1, gain: 2}

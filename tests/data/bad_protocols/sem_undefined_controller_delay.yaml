# expect 6:17: 'C4', which is not defined
name: bad
controllers: {C1: {preset: C1}}
phases:
  - kind: delay_preference
    controller: C4

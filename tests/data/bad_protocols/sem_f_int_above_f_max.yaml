# expect 7:16: above safety.f_max_n
name: bad
phases:
  - kind: step
safety: {f_max_n: 30}
controllers:
  C3: {preset: C3}

# expect 6:6: controller X has w;
name: bad
phases:
  - kind: step
controllers:
  X: {w: 0.5}

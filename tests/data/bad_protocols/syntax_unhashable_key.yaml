# expect 3:3: plain names as keys
name: bad
? [a, b]
: 1
phases: [{kind: step}]

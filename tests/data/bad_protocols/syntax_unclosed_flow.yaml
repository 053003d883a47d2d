# expect 4:1: expected ',' or ']'
name: bad
phases: [{kind: step}

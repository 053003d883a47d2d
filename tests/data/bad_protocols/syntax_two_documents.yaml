# expect 4:1: one YAML document per file
name: bad
phases: [{kind: step}]
---
name: other

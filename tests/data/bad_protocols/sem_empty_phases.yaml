# expect 3:9: phases is empty
name: bad
phases: []

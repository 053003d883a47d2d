# expect 2:7: no tags
name: !!python/object:os.system bad
phases: []

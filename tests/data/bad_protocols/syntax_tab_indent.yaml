# expect 4:1: never tabs
name: bad
phases:
	- kind: step

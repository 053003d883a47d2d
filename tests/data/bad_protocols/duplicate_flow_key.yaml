# expect 6:27: duplicate key 'url'
name: bad
phases:
  - kind: step
hardware:
  hand: {url: "a", id: 1, url: "b"}

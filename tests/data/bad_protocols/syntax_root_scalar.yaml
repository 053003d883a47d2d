# expect 2:1: allowed: a mapping
just some text

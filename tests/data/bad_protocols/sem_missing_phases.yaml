# expect 2:1: lacks the key 'phases'
name: bad
description: nothing to do

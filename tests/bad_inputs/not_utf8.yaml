# expect: not UTF-8
name: café

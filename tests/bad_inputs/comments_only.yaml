# expect: is empty
# nothing but comments

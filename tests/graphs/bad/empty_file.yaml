# expect 1:1 must be a YAML mapping

# expect 7:11 unterminated quote: the opening " here is never closed
# and the rest of the file was read as its text
# and close the quoted text with a matching quote
spillway: 1
nodes:
  base:
    type: "test.Constant
    params: {value: 1.5}
outputs: [base]

# A misspelt key inside the path: refused with file:line, the key and the keys expected.
name: typo
path:
  type: square
  side_m: 0.1
  centre: [0.89, 0.0, 1.295]

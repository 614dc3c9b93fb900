name: broken
path: {type: line, from_m: [0.89, 0, 1.2], to_m: [0.9, 0, 1.3]

data:
  name: cl_default
  synthetic:
    n_segments: 4
    novel_line_segments: [3]
model:
  epochs: 3

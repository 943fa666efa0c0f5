data:
  name: cl_variant
control_learning:
  epochs: 2
  max_seconds: 0

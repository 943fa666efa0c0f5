# Smoke-test configuration: a few short synthetic segments, the paper's model, few epochs.
# snakemake --cores 2 --configfile config/quick.yaml   (a few minutes on 2 cores)
# Keys not given here take the values of config/config.yaml (Snakemake merges both files).

data:
  name: quick              # results/quick/
  synthetic:
    n_segments: 6          # 1 train + 5 test
    duration_s: 12.0
    novel_line_segments: [3]

model:
  epochs: 3

linear:
  orders: [8, 32, 128]

diagnostics:
  nperseg: 4096

figures:
  showcase_after_min: 10

record:
  decimate: 8

workflow:
  segments_per_job: 2      # three batches of two: exercises the batching


# bench_service measurement of the time-varying controllers (issue 21): no forecaster needed (persistence only)
predictors: [persistence]
controllers: [feedforward, feedforward_adaptive, supervised]

# The faults study at a larger scale (docs/faults.md): every fault kind on 4 test minutes (first 5 s each),
# the adaptive ones and the supervisor among the controllers, plus longer faults.
#   snakemake --cores 2 faults --configfile config/faults.yaml
# Keys not given here take the values of config/config.yaml (Snakemake merges both files).

faults:
  enabled: true
  segments: 4
  duration_s: 5.0
  controllers: null        # the top-level list (feedforward, the adaptive ones, the supervisor)
  inject:
    - {kind: missing, start_s: 1.5, duration_ms: 500.0, rate: 0.2}
    - {kind: missing, start_s: 1.5, duration_ms: 2.0}
    - {kind: stale, start_s: 1.5, duration_ms: 500.0, rate: 0.2}
    - {kind: outlier, start_s: 1.5, duration_ms: 0.0, magnitude: 5.0}
    - {kind: outlier, start_s: 1.5, duration_ms: 100.0, magnitude: 1.0, rate: 0.05}
    - {kind: blackout, start_s: 1.5, duration_ms: 5.0}
    - {kind: blackout, start_s: 1.5, duration_ms: 30.0}
    - {kind: step, start_s: 1.5, duration_ms: 200.0, magnitude: 0.5}
    - {kind: stuck, start_s: 1.5, duration_ms: 20.0}

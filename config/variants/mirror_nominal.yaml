# Reference for config/variants/mirror_error_f-10.yaml: the first 12 minutes of the default
# twin, the feedforward family and the supervisor, mirror model right.
# snakemake --cores 2 --configfile config/variants/mirror_nominal.yaml
data:
  name: variant_mirror_nominal
  synthetic:
    n_segments: 12
    novel_line_segments: [5]   # one 67.7 Hz minute (the default twin has its six beyond segment 11)
controllers: [feedforward, feedforward_robust, feedforward_adaptive, feedforward_identified, supervised]
supervisor:
  learned: feedforward_identified
control:
  mirror_readback: true   # the mirror reports its position: feedforward_identified fits to it
figures:
  showcase_after_min: 5

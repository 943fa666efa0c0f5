# The mirror 10 % slower than every controller's model (control.mirror_error): what a fixed
# design loses, and what the feedforward that identifies the mirror from its position
# readback (feedforward_identified) keeps. Compare with config/variants/mirror_nominal.yaml.
# snakemake --cores 2 --configfile config/variants/mirror_error_f-10.yaml
data:
  name: variant_mirror_error_f-10
  synthetic:
    n_segments: 12
    novel_line_segments: [5]   # one 67.7 Hz minute (the default twin has its six beyond segment 11)
controllers: [feedforward, feedforward_robust, feedforward_adaptive, feedforward_identified, supervised]
supervisor:
  learned: feedforward_identified
control:
  mirror_readback: true   # the mirror reports its position: feedforward_identified fits to it
  mirror_error:
    f_pct: -10.0
figures:
  showcase_after_min: 5

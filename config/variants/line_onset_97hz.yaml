# Twin variant B: a novel 97 Hz line that starts 25 s into its minutes (a gantry switched on
# mid-minute), other seed, modes 10 % lower.  Used to measure how fast adaptive controllers recover.
# snakemake --cores 2 --configfile config/variants/line_onset_97hz.yaml
data:
  name: variant_line_onset_97hz
  synthetic:
    seed: 314
    n_segments: 12
    novel_line_hz: 97.0
    novel_line_segments: [3, 7, 8]
    novel_line_onset_s: 25.0
    mode_scale: 0.9
figures:
  showcase_after_min: 20

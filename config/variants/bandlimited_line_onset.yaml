# Twin variant C' (issue 18): band-limited to a quarter of Nyquist and noise-free (as bandlimited.yaml)
# with a novel 97 Hz line starting 25 s into its minutes: adaptation must recover on a signal whose
# covariance is nearly singular. snakemake --cores 2 --configfile config/variants/bandlimited_line_onset.yaml
data:
  name: variant_bandlimited_line_onset
  synthetic:
    seed: 314
    n_segments: 8
    novel_line_hz: 97.0
    novel_line_segments: [3, 6]
    novel_line_onset_s: 25.0
    bandlimit: 0.25
    sensor_noise: 0.0

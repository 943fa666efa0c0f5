# Twin variant C (issue 18): the real recordings' class. Every minute low-passed to a quarter of the
# Nyquist frequency (zero phase) and without sensor noise, like a camera sampling a slow jitter far
# faster than its bandwidth, or a pre-filtered / decimated diagnostic. Before the safe refits
# (docs/adaptation_safety.md) this class made the adaptive controllers burst at refit starts.
# 8 segments (1 train + 7 test, as the real replay): snakemake --cores 2 --configfile config/variants/bandlimited.yaml
data:
  name: variant_bandlimited
  synthetic:
    n_segments: 8
    novel_line_segments: [3, 6]
    bandlimit: 0.25
    sensor_noise: 0.0

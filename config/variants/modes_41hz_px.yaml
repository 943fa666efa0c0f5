# Twin variant A (not the default twin; for testing what must not depend on it):
# other seed, every structural mode 25 % higher, a novel line at 41.3 Hz (inside the
# modes' band, where a static filter's response is arbitrary) in two of eleven test minutes,
# pixel units with a large offset.  snakemake --cores 2 --configfile config/variants/modes_41hz_px.yaml
data:
  name: variant_modes_41hz_px
  synthetic:
    seed: 2718
    n_segments: 12
    novel_line_hz: 41.3
    novel_line_segments: [4, 9]
    mode_scale: 1.25
    scale: 0.35              # px per um
    offset: [412.0, 287.5]   # beam centre on the camera (px)
    units: px
figures:
  showcase_after_min: 20

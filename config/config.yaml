# predictive-pointing: the paper's settings. Every key is validated against
# workflow/schemas/config.schema.yaml (unknown keys and wrong types stop the run).

data:
  source: synthetic        # synthetic (offline PHELIX twin) | rodare (record 4034) | local (your folder)
  name: null               # results folder name under results/; null -> the source's name
  path: null               # local: folder of recordings (csv/tsv/txt/npy/npz); rodare: download folder (null -> results/<name>/raw)
  train_segment: 0         # position (in time order) of the segment that trains; all others test
  rodare:
    url: https://rodare.hzdr.de   # Invenio site
    record: 4034                   # PHELIX pointing data (111 one-minute files)
    timeout_s: 60                  # per request
    retries: 4                     # attempts on transient errors, exponential backoff
  synthetic:
    seed: 4034               # every segment is a pure function of (seed, segment number)
    n_segments: 111          # 1 train + 110 test, like the real set
    duration_s: 60.0         # seconds per segment
    ts_ms: 0.244             # sample period of the PHELIX MAS
    novel_line_hz: 67.7      # the "gantry" line absent from training
    novel_line_segments: [27, 28, 29, 64, 65, 93]   # test segments carrying it (never the training one)

model:                     # the paper's Patch-MLP (section "Patch MLP")
  window: 2000             # N samples per axis
  patch: 100               # P samples per patch and axis (M = N/P = 20 patches)
  d_model: 256             # patch embedding width
  hidden: [512, 128]       # ReLU layers after concatenation; output Linear(128, 2)
  horizon: 5               # forecast offset Delta in samples (1.22 ms at Ts = 0.244 ms)
  epochs: 50               # passes over the training windows
  batch_size: 256          # windows per Adam step (the paper does not say; see README)
  lr: 0.001                # Adam learning rate
  lr_schedule: cosine      # constant | cosine (per-step decay to 0); the paper does not say (see README)
  val_fraction: 0.2        # last 20 % of the training minute validates (temporal split)
  seed: 0                  # torch and numpy seed (same seed and threads -> same losses)
  trainer: fast            # fast (FFT over contiguous windows, same model and loss) | plain (reference)
  chunk: 1024              # fast trainer: contiguous windows per FFT chunk (one Adam step each)
  device: auto             # auto (CUDA when torch sees a GPU, else CPU) | cpu | cuda (an error without a GPU); training and forecasting
  threads: 2               # torch threads for training and inference

predictors: [persistence, linear, patchmlp]   # forecasters feeding the predictive PID; the oracle is always added
controllers: [feedforward]  # further controllers (control/registry.py): feedforward (control-aware FIR), ...

linear:                    # least-squares (Wiener) predictor on the same window
  orders: [8, 16, 32, 64, 128, 256]   # candidate orders per axis, chosen by validation MSE
  ridge: 1.0e-6            # relative Tikhonov regularisation

control:
  mirror:
    f_hz: 200.0            # natural frequency of the tip-tilt mirror
    zeta: 0.35             # damping ratio
  delay_ms: 0.6            # system latency seen by the traditional PID
  model_latency_ms: 0.3    # inference latency of the forecaster
  use_measured_latency: false   # true: take model latency from results/bench (streaming p99)
  lead: 0                  # predictive PID follows the forecast of d[k + lead]; the paper: 0
  pid:
    tune: true             # tune once on the training segment for the traditional PID
    kp: 0.5                # used when tune is false (and as the tuner's start)
    ki: 0.05               # per-sample integral gain (eq. 1: Ki * sum e)
    kd: 0.0                # derivative gain, in seconds (eq. 1: Kd (e[k]-e[k-1]) / Ts)
    min_stability_margin: 0.5   # tuner keeps min |1 + C G| >= this (peak sensitivity <= 2: >= 6 dB, >= 29 deg)
  feedforward:
    taps: 64               # FIR length per axis
    ridge: 1.0e-6          # relative Tikhonov regularisation
    mismatch_pct: [-10, -5, 5, 10]   # mirror-model errors (f and zeta) for the sensitivity test

metrics:
  fwhm_bins: 200           # histogram bins over [min, max] for FWHM (half-max crossings interpolated)

diagnostics:
  nperseg: 8192            # Welch segment length for spectra (0.5 Hz resolution at 0.244 ms)
  fmax_hz: 300.0           # highest frequency considered
  excess_db: 10.0          # a peak is novel if it exceeds the training spectrum by this much
  prominence_db: 6.0       # and stands out of its own spectrum's neighbourhood by this much

figures:
  showcase_after_min: 135  # the paper's showcase segment: about 2 h 15 min after training

record:
  segments: [train, showcase, degraded]   # which segments get a Rerun recording
  decimate: 4              # keep every n-th sample in recordings

sweep:                     # design-space sweep (snakemake sweep; not part of `all`)
  table: config/sweep.tsv  # one row per point, columns are dotted config keys (control.*, model.horizon)
  metric: rms              # rms | p2v | fwhm: the metric of the heat maps (summary.csv has all three)

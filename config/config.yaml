# predictive-pointing: the paper's settings. Every key is validated against
# workflow/schemas/config.schema.yaml (unknown keys and wrong types stop the run).

data:
  source: synthetic        # synthetic (offline PHELIX twin) | rodare (record 4034) | local (your folder)
  name: null               # results folder name under results/; null -> the source's name
  path: null               # local: folder of recordings (csv/tsv/txt/dat/npy/npz/mat/h5); rodare: download folder (null -> results/<name>/raw)
  train_segment: 0         # position (in time order) of the segment that trains; all others test
  columns:                 # local/rodare: which columns hold time, x and y, where detection cannot tell
    time: null             #   a header/field/variable/dataset name, or a 0-based position for files without a header; null: detect
    x: null                #   (detected: t, time, timestamp, zeit, "Time [s]" ...; x, x_pos, "X centroid [px]" ...)
    y: null                #   as x, for the vertical axis
  time_unit: auto          # auto (a unit in the name, "Time [ms]", else seconds; date-time text is parsed) | s | ms | us | ns | datetime
  time_format: null        # strftime format of date-time text that is not ISO 8601 or dd.mm.yyyy hh:mm:ss.f, e.g. "%m/%d/%Y %H:%M:%S.%f"
  decimal: auto            # auto (a decimal comma, 0,183, is recognised unless "," separates the columns) | "." | ","
  gaps:                    # local/rodare: recordings with dropped frames (a missing timestamp step; docs/faults.md)
    mode: fill             # fill (up to max_frames missing frames per recording, by method, masked) | refuse (any gap)
    max_frames: 5          # more missing frames in one recording (in all) refuse it, naming file, time and length
    method: linear         # linear (between the neighbouring frames) | hold (the frame before)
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
    novel_line_onset_s: null # null: the line fills its minutes; a number: it starts that far into each (variants)
    mode_scale: 1.0          # variants: every structural mode's frequency times this
    scale: 1.0               # variants: output units per micrometre
    offset: [0.0, 0.0]       # variants: constant beam position added (output units)
    units: um                # unit label of the output
    bandlimit: null          # null: the twin as is; a fraction f of Nyquist: low-passed to f x Nyquist (zero phase, after
                             #   everything else), like a camera sampling a slow jitter (docs/adaptation_safety.md)
    sensor_noise: 1.0        # white sensor noise x the twin's 0.06 um per axis; 0: noise-free (with bandlimit: real-data-like)

model:                     # the paper's Patch-MLP (section "Patch MLP")
  window: 2000             # N samples per axis
  patch: 100               # P samples per patch and axis (M = N/P = 20 patches)
  d_model: 256             # patch embedding width
  hidden: [512, 128]       # ReLU layers after concatenation; output Linear(128, 2)
  horizon: 5               # forecast offset Delta in samples (1.22 ms at Ts = 0.244 ms)
  epochs: 0                # passes over the training windows after the init; 0 with init linear: the least-squares
                           #   warm start as it is (validation MSE 1.1193e-4; 6 fine-tuning epochs, ~70-110 s on 2 cores,
                           #   reach 1.1156e-4, -0.3 %; docs/measurements/fast_workflow/README.md); the paper: 50 with init random;
                           #   at 0 the forecast runs on the warm start's 4 live units (~0.05 s a minute), fine-tuned on all (~1.3 s)
  batch_size: 256          # windows per Adam step (the paper does not say; see README)
  lr: 0.001                # Adam learning rate with init: random (the paper's setting)
  lr_schedule: cosine      # constant | cosine (per-step decay to 0); the paper does not say (see README)
  init: linear             # linear: warm start = the least-squares linear predictor set exactly into this
                           #   architecture (its front end is a linear FIR bank), then fine-tuned with finetune_lr;
                           #   random: PyTorch's init trained with lr (the paper; 50 epochs stay ~1.6x above linear,
                           #   docs/measurements/training_quality/)
  init_orders: [8, 16, 32, 64, 128, 256, 512]   # init linear: LS orders per axis (<= window), the best on
                           #   validation; 512 beats 256 on both twins, 1024 not (and fits ~3x slower)
  init_ridge: 1.0e-6       # init linear: relative Tikhonov regularisation of that LS fit
  finetune_lr: 1.0e-5      # Adam learning rate after the linear warm start; 4-epoch sweep, best val MSE: 1e-6 1.141e-4,
                           #   3e-6 1.134e-4, 1e-5 1.127e-4, 1e-4 1.125e-4 (noisiest) vs linear 1.169e-4
  val_fraction: 0.2        # last 20 % of the training minute validates (temporal split)
  seed: 0                  # torch and numpy seed (same seed and threads -> same losses)
  trainer: fast            # fast (FFT over contiguous windows, same model and loss) | plain (reference)
  chunk: 1024              # fast trainer: contiguous windows per FFT chunk (one Adam step each)
  device: auto             # auto (CUDA when torch sees a GPU, else CPU) | cpu | cuda (an error without a GPU); training and forecasting
  threads: 2               # torch threads for training and inference

predictors: [persistence, linear, patchmlp]   # forecasters feeding the predictive PID; the oracle is always added
retrain:                   # predictor patchmlp_retrained: the paper's "retrain on the latest minute" remedy
  epochs: 5                # fine-tuning epochs on the previous minute when it shows a line training lacked
  lr: 2.0e-4               # fine-tuning learning rate (from the trained model's weights and scaler)

# further controllers (control/registry.py), beside the traditional PID and one predictive PID per predictor:
#   feedforward (control-aware FIR), feedforward_adaptive and linear_adaptive (adapted online, section
#   adaptive), supervised (PID in shadow vs a learned one, section supervisor); control-aware learning:
#   feedforward_robust, feedforward_neural, feedforward_neural_robust, patchmlp_control (section control_learning);
#   feedforward_identified (the mirror fitted from its position readback, section identification);
#   lqg (identified vibration modes, Kalman + LQR, section lqg; ~0.1 s CPU a minute), lqg_adaptive (opt-in: ~1.4 s a minute)
controllers: [feedforward, feedforward_adaptive, linear_adaptive, supervised, lqg]   # see above

linear:                    # least-squares (Wiener) predictor on the same window
  orders: [8, 16, 32, 64, 128, 256]   # candidate orders per axis, chosen by validation MSE
  ridge: 1.0e-6            # relative Tikhonov regularisation

control:
  mirror:
    f_hz: 200.0            # natural frequency of the tip-tilt mirror
    zeta: 0.35             # damping ratio
  sensing: upstream        # upstream (paper: every controller sees d, delay_ms late) | downstream (the sensor
                           # after the mirror reads d - m + noise; the PID acts on it, the others on d_hat = y + G_model u)
  servo_gains: sensing     # gains of the predictive PIDs' servo: sensing (tuned for this sensing, as the traditional
                           # PID's) | upstream (downstream too: faster, but a mirror error can destabilise the d_hat loop)
  noise:                   # white sensor noise (both sensings; none by default, as in the paper)
    level: 0.0             # std as a fraction of the training segment's raw RMS, per axis
    floor: false           # true: add the recording's own white-noise floor (pid.json noise_floor) in quadrature
    floor_band: 0.8        # the floor is the median PSD above this fraction of Nyquist (training segment)
    seed: 0                # segment <id>'s noise is drawn from (seed, crc32(id)): the same for every controller
  mirror_error:            # the true mirror vs control.mirror (the model every controller is designed with)
    f_pct: 0.0             # natural frequency off by this many per cent
    zeta_pct: 0.0          # damping ratio off by this many per cent
  mirror_readback: false   # the mirror reports its position (strain gauge / capacitive sensor): downstream,
                           # d_hat = y + the measured m for every controller (exact whatever the model);
                           # feedforward_identified needs it (it fits the mirror to it)
  readback:                # the readback is a sensor too (used with mirror_readback, downstream; docs/faults.md)
    noise: 0.0             # white readback noise, std as a fraction of the training raw RMS (the mirror follows d)
    seed: 0                # drawn from (seed, crc32(<id>:readback)): independent of the beam sensor's noise
    dropout_start_s: 0.0   # a window where the readback is missing: d_hat = y + G_model u there (faults.inject's
                           #   kind readback_dropout gives more, with the faults study)
    dropout_s: 0.0         # its length (0: no dropout)
  relaxation:              # downstream loop through d_hat, closed by waveform relaxation (control/downstream.py)
    tol: 1.0e-5            # stop when max |F(d_hat) - d_hat| <= tol x std(d + noise) (fixed-point residual)
    max_iter: 30           # controller runs before the loop is reported as diverging
  delay_ms: 0.6            # system latency seen by the traditional PID
  model_latency_ms: 0.3    # inference latency of the forecaster
  use_measured_latency: false   # true: take model latency from results/bench (streaming p99)
  lead: 0                  # predictive PID follows the forecast of d[k + lead]; the paper: 0
  pid:
    tune: true             # tune once on the training segment for the traditional PID
    kp: 0.5                # used when tune is false (and as the tuner's start)
    ki: 0.05               # per-sample integral gain (eq. 1: Ki * sum e)
    kd: 0.0                # derivative gain, in seconds (eq. 1: Kd (e[k]-e[k-1]) / Ts)
    min_stability_margin: 0.5   # tuner keeps min |1 + L| >= this (peak sensitivity <= 2: >= 6 dB, >= 29 deg); L = C G, downstream C D G
    tune_skip_s: 0.05      # seconds at the start of the training segment the tuner ignores (loop start)
    starts: 3              # Nelder-Mead runs: from kp/ki/kd and from the best starts - 1 points of the start grid
    maxiter: 200           # iterations (and evaluations) per Nelder-Mead run
    max_pole_radius: 0.9999   # candidates with a closed-loop pole this far out count as unstable
  feedforward:
    taps: 64               # FIR length per axis
    ridge: 1.0e-6          # relative Tikhonov regularisation
    mismatch_pct: [-10, -5, 5, 10]   # mirror-model errors (f and zeta) for the sensitivity test
    sensitivity_fit_fraction: 0.8    # the sensitivity test fits on this first part of the training segment, tests on the rest

realism:                   # robustness table tables/realism.csv (snakemake realism; reductions vs the PID in the same loop)
  sensing: [downstream]    # sensings of the grid (upstream | downstream)
  noise_levels: [0.0, floor]   # sensor noise: fractions of the training raw RMS (e.g. 0.05), or floor (the recording's own)
  mirror_error_pct: [0, -10, 10]     # true mirror f and zeta off from the model by these per cent (both at once)
  segments: 3              # test segments, evenly spaced in time
  duration_s: 5.0          # first seconds of each (null: the whole segment); keeps the job near a minute
  controllers: [feedforward]   # beyond the PIDs (null: the top-level list; the adaptive ones and the supervisor
                               #   add ~85 s CPU per segment: each relaxation run reruns their adaptation)
  readback: null           # readback dimension: false (none), true (control.readback), a noise level (readback with it);
                           #   null: control.mirror_readback and control.readback as set (one value, today's grid)

metrics:
  fwhm_bins: 200           # histogram bins over [min, max] for FWHM (half-max crossings interpolated)
  paper_controller: patchmlp   # the predictive controller set beside the paper's table and in its figures (absent: the first predictive PID)

diagnostics:
  nperseg: 8192            # Welch segment length for spectra (0.5 Hz resolution at 0.244 ms)
  fmax_hz: 300.0           # highest frequency considered
  excess_db: 10.0          # a peak is novel if it exceeds the training spectrum by this much
  prominence_db: 6.0       # and stands out of its own spectrum's neighbourhood by this much
  line_hz: 67.7            # a line to ask about in diagnostics/line_association.csv (null: only lines found in degraded minutes)
  line_tol_hz: 1.0         # peaks within this distance count as the same line

figures:
  showcase_after_min: 135  # the paper's showcase segment: about 2 h 15 min after training

record:
  segments: [train, showcase, degraded]   # which segments get a Rerun recording
  decimate: 4              # keep every n-th sample in recordings

workflow:                  # how the workflow cuts the work into jobs (never changes a result)
  segments_per_job: 28     # minutes forecast and simulated in one process (one simulate job per batch): a process
                           #   costs ~3.4 s CPU before its first minute, a minute ~1.3 s; 28 -> 4 even batches for 111
                           #   minutes on 2 cores, a changed minute reruns 28 (56: 2 batches, ~7 s less CPU in all;
                           #   docs/measurements/fast_workflow/batch_cost.txt)

sweep:                     # design-space sweep (snakemake sweep; not part of `all`)
  table: config/sweep.tsv  # one row per point, columns are dotted config keys (control.*, model.horizon)
  metric: rms              # rms | p2v | fwhm: the metric of the heat maps (summary.csv has all three)

control_learning:          # control-aware learning (stage train-control, model/control_train.py; DESIGN section 5)
  epochs: 10               # passes over the training items (from a warm start few are enough)
  lr: 1.0e-5               # Adam learning rate (warm start: small, or the first steps undo it)
  lr_schedule: cosine      # constant | cosine (per step, to 0 over all epochs)
  chunk: 1024              # contiguous residual samples per Adam step (FFT front end + mirror convolution)
  max_seconds: 60          # per variant: stop after the epoch that passes this wall time (0: no limit)
  seed: 0                  # torch and numpy seed
  response_tol: 1.0e-6     # mirror / PID-loop impulse responses truncated below this fraction of their peak
  warm_taps: 512           # neural FFs: taps of the linear FF they start from (<= model.window; control.feedforward.ridge)
  inference: fast          # fast (FFT overlap-save) | plain (window by window, exactly causal) in simulate
  feedforward: {}          # overrides of epochs / lr / lr_schedule / chunk / max_seconds / seed for the neural FFs
  forecaster: {}           # the same overrides for patchmlp_control (forecaster fine-tuned on the PID residual)
  robust:                  # feedforward_robust (linear) and feedforward_neural_robust
    spread_pct: 10         # drawn mirrors: f and zeta each uniform in (1 +- spread/100) x the model's; also the model error
                           #   the adaptive feedforward's refits must keep the d_hat loop stable with (downstream, no readback)
    n_draws: 8             # drawn mirrors (stacked LS regressors / mean residual power over them)
    seed: 0                # seed of the draws
    sensitivity_pct: [-20, -10, -5, 5, 10, 20]   # true-mirror errors of the sensitivity table (with control.feedforward.mismatch_pct)

adaptive:                  # online adaptation (control/adaptive.py): exponentially-forgetting least squares
  feedforward:             # feedforward_adaptive: the control-aware FIR, adapted from the offline fit
    enabled: true          # false: the offline filter, frozen (equals feedforward exactly)
    mode: block            # block (refit every `block` samples; measured: ~8x cheaper than rls, same gains) | rls (per sample, numba; refused unless holdout 0, trust .inf, crossfade 0: per-sample updates cannot be vetted)
    memory_ms: 1000.0      # forgetting time constant (lambda = exp(-Ts/memory)): ~4100 samples at 0.244 ms
    block: 256             # targets per refit (62 ms): recovery ~0.1 s from a line's onset; 1024 -> ~0.3-0.5 s
    blend: 1.0             # CACAO gain g: h <- (1-g) h + g h_ls per refit (g < 1 only slowed recovery)
    prior_samples: 4096    # the offline fit counts as this many samples of the segment's first block (forgotten); .inf freezes
    anchor: 0.0            # persistent pull to the offline fit, x trace(R)/taps (1e-6 and more cost 5-10 % RMS in tests)
    max_condition: 1.0e+12   # safe refits (control/safe_refit.py): ridge to the offline fit capping the covariance's condition
    holdout: 64              # newest targets of each block held out: a refit acts only if it leaves less error on them
    trust: 3.0               # a refit may change the predicted output on them by at most this x their RMS (scaled down)
    crossfade: 32            # output samples (7.8 ms) over which a new filter's command fades in (bumpless)
    intercept: true        # adapt a constant command offset too (robust to the beam's absolute offset)
  linear:                  # linear_adaptive: the linear predictor's leading lags adapted, feeding the predictive PID
    enabled: true          # false: the offline predictor (equals linear)
    mode: block            # block | rls (as above)
    memory_ms: 1000.0      # forgetting time constant
    block: 256             # targets per refit
    blend: 1.0             # CACAO gain
    prior_samples: 4096    # weight of the offline coefficients (forgotten); .inf freezes
    anchor: 0.0            # persistent pull to the offline coefficients
    max_condition: 1.0e+12   # safe refits (control/safe_refit.py): ridge to the offline fit capping the covariance's condition
    holdout: 64              # newest targets of each block held out: a refit acts only if it leaves less error on them
    trust: 3.0               # a refit may change the predicted output on them by at most this x their RMS (scaled down)
    crossfade: 32            # output samples (7.8 ms) over which a new filter's command fades in (bumpless)
    max_order: 32          # lags per axis adapted (the rest stay offline): cost ~ (1 + 2 max_order)^2 per sample
    objective: residual    # residual (of the PID loop it feeds: d - T f, filtered-x) | forecast (forecast error, as offline)

supervisor:                # supervised (control/supervisor.py): traditional PID in shadow vs one learned controller
  learned: feedforward_adaptive   # the learned candidate (must be in `controllers` too)
  window_ms: 50.0          # sliding window of the residual power comparison
  ratio: 1.2               # hysteresis: switch only when the other's power x ratio < the active one's
  dwell_ms: 100.0          # minimum time between two switches of one axis
  blend_ms: 10.0           # bumpless transfer: the command crossfades over this time
  fallback_hold_ms: 0.0    # after a fallback to the PID stay at least this long (1000: failing static FF loses 5 % not 10 % after a line's onset, but the adaptive FF loses 7-20 %)
  guard: 10.0             # per-sample guard: the learned command's next mirror position outside the recent signal range by more than
                           #   this x its std hands the mirror to the PID on that sample (a step's FIR overshoot reaches ~5)
  guard_window_ms: 250.0   # the guard's recent std: over this window, causal
  guard_hold_ms: 250.0     # after a guard trip stay on the PID at least this long
  peaks: true              # switch to the learned controller only if its window peak |residual| is lower too (P2V, not only power)
  saturation_ms: 10.0      # the learned command may sit on an actuator limit (where the PID's does not) this long within
                           #   saturation_window_ms before that trips the guard (a brief touch is no failure; 0: trip on every such sample);
                           #   a saturated sample trips at once where the learned residual's energy over that window (measured) is
                           #   above ratio x the PID's (docs/faults.md: seg001 with the actuator 0.653/0.743 at 0 -> 0.369/0.397)
  saturation_window_ms: 50.0   # the window of that count and that energy, causal
  fault_hold_ms: 0.0       # after a trip on an invalid frame alone the learned candidate may return this long after the last one,
                           #   and once its comparison window holds no invalid frame (null: wait as after any trip, guard_hold_ms)

identification:            # feedforward_identified (control/mirror_id.py): the mirror fitted from its position readback
  identify_s: 1.0          # readback seconds of each run fitted (output-error LS of g G(f, zeta)); the model before that
                           # (the readback's noise and dropout: control.readback, the same sensor d_hat reads)

lqg:                       # lqg / lqg_adaptive (control/lqg.py, docs/lqg_and_bound.md): Kalman + LQR on identified lines
  max_modes: 8             # cap on the lines modelled per axis (strongest first)
  peak_db: 10.0            # a line: a spectral peak this many dB above the running-median background
  nperseg: 16384           # Welch segment length of the identification (0.25 Hz at 0.244 ms)
  median_hz: 20.0          # width of the running median that is the background under the lines
  background_order: 8      # AR order of the background
  measurement_noise: 1.0e-3   # Kalman measurement noise, x the axis variance (1e-6: 1-5 % lower RMS upstream, but
                           #   the downstream loop is unstable with a 10 % mirror error; docs/lqg_and_bound.md)
  control_weight: 1.0e-6   # rho of the LQR cost (d - m)^2 + rho u^2
  adaptive:                # lqg_adaptive: causal re-identification
    period_s: 10.0         # re-identify this often
    window_s: 20.0         # on this much of the newest data (before the hold-out)
    check_s: 1.0           # look for a line the model lacks this often (on the newest check_s); one found: refit now
    holdout_s: 1.0         # newest data kept out of the fit; the candidate must beat the model in use there
    crossfade_ms: 20.0     # bumpless switch: the commands crossfade over this time
    line_tol_hz: 2.0       # a line farther than this from every modelled one is new

bound:                     # the minimum-variance h-step bound per test minute and axis (bound.py, tables/bound.csv)
  enabled: true            # false: no bound table, no attainable-reduction columns
  order: 512               # lags of the least-squares h-step predictor (covariance method, on the minute itself);
                           #   128 -> 256 -> 512 -> 1024 lowers it 4 / 3.5 / 1.2 % (twin; docs/lqg_and_bound.md)
  tolerance: 0.02          # a controller's RMS below bound x (1 - tolerance) is flagged (the order's truncation)

actuator:                  # the mirror's limits (control/actuator.py, docs/faults.md); off: an ideal mirror, as in the paper
  enabled: false           # true: every controller of the simulate stage passes its command through the limits below (upstream or
                           #   downstream; the realism grid stays ideal); export writes them into the bundles (docs/bench.md;
                           #   centre: mean becomes the training segment's mean there); the faults study always uses them
  stroke: 100.0            # full range, peak to peak, in the signal's units (the twin: um; its minutes span ~20 um P2V)
  slew_per_ms: 1000.0      # fastest command change, units per ms (the beam: ~3 um/ms; the FF commands ~50, the adaptive FF ~460)
  dac_bits: 16             # driver resolution over the stroke (0: continuous); 16 bits of 100 um: 1.5 nm steps
  anti_windup: true        # PID: conditional integration (clamping) while a limit acts
  centre: mean             # the stroke is centred on the segment's mean beam position (alignment) | start (its first sample)
  saturation_feedback: true   # the adaptive fits leave out the targets a limit touched, lqg's mirror state follows the stroke and DAC (false: as if the mirror followed every command)

faults:                    # sensor faults (control/faults.py, snakemake faults -> tables/faults.csv; docs/faults.md)
  enabled: false           # true: the faults rule is part of `all` (config/quick.yaml and config/faults.yaml turn it on)
  inject:                  # run one at a time; start_s from the segment's start; magnitude in the segment's raw P2V
    - {kind: missing, start_s: 1.0, duration_ms: 200.0, rate: 0.2}   # dropped frames (the camera flags them)
    - {kind: stale, start_s: 1.0, duration_ms: 200.0, rate: 0.2}     # a frame repeats the previous one (no flag)
    - {kind: outlier, start_s: 1.0, duration_ms: 0.0, magnitude: 5.0}   # one absurd centroid (no flag)
    - {kind: blackout, start_s: 1.0, duration_ms: 30.0}              # no frames at all (flagged)
    - {kind: step, start_s: 1.0, duration_ms: 200.0, magnitude: 0.5}    # the beam itself steps (a bumped mount)
    - {kind: stuck, start_s: 1.0, duration_ms: 20.0}                 # the sensor repeats one value (no flag)
    # also {kind: readback_dropout, start_s, duration_ms}: the mirror's readback drops out (downstream with
    # control.mirror_readback; d_hat = y + G_model v there; skipped otherwise)
  detector:                # causal detector of the faults a camera does not flag
    enabled: true          # false: controllers trust every frame the camera does not flag
    stale: true            # a frame bit-identical to the previous one is stale (repeated / stuck)
    outlier_sigma: 8.0     # a frame farther than this x the running RMS step (x frames since the last good one) is an outlier
    memory_ms: 50.0        # memory of that running RMS step
    max_reject_ms: 2.0     # after this long rejecting, the new level is accepted (a real step, not an outlier)
  segments: 2              # test segments, evenly spaced in time
  duration_s: 3.0          # first seconds of each (null: the whole segment)
  after_ms: 100.0          # the window after each fault that the table reports
  recovery_tol: 0.1        # recovered: the residual's deviation from its fault-free run is within this x the fault-free residual
  recovery_window_ms: 10.0 # RMS window of that comparison
  controllers: [feedforward]   # beyond the PIDs (null: the top-level list; the adaptive ones cost 0.02-0.07 s CPU per simulated second and run, docs/faults.md)
  windup:                  # the anti-windup check: stroke = stroke_p2v x the segment's P2V, a step of step_p2v x P2V
    stroke_p2v: 1.5        # the mirror's stroke, x the segment's raw P2V
    step_p2v: 2.0          # the beam's step, x that P2V (saturates the mirror)
    hold_ms: 200.0         # held this long, then removed
    start_s: 1.0           # when the step comes

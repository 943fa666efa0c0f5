$schema: "https://json-schema.org/draft/2020-12/schema"
description: Configuration of the predictive-pointing workflow (see config/config.yaml for comments).
type: object
additionalProperties: false
properties:
  data:
    type: object
    additionalProperties: false
    default: {}
    properties:
      source: {type: string, enum: [synthetic, rodare, local], default: synthetic}
      name: {type: ["string", "null"], pattern: "^[A-Za-z0-9_.-]+$", default: null}
      path: {type: ["string", "null"], default: null}
      train_segment: {type: integer, minimum: 0, default: 0}
      columns:
        type: object
        additionalProperties: false
        default: {}
        properties:
          time: {type: ["string", "integer", "null"], minimum: 0, default: null}
          x: {type: ["string", "integer", "null"], minimum: 0, default: null}
          y: {type: ["string", "integer", "null"], minimum: 0, default: null}
      time_unit: {type: string, enum: [auto, s, ms, us, ns, datetime], default: auto}
      time_format: {type: ["string", "null"], minLength: 1, default: null}
      decimal: {type: string, enum: [auto, ".", ","], default: auto}
      gaps:
        type: object
        additionalProperties: false
        default: {}
        properties:
          mode: {type: string, enum: [fill, refuse], default: fill}
          max_frames: {type: integer, minimum: 0, default: 5}
          method: {type: string, enum: [linear, hold], default: linear}
      rodare:
        type: object
        additionalProperties: false
        default: {}
        properties:
          url: {type: string, pattern: "^https?://", default: "https://rodare.hzdr.de"}
          record: {type: integer, minimum: 1, default: 4034}
          timeout_s: {type: number, exclusiveMinimum: 0, default: 60}
          retries: {type: integer, minimum: 1, default: 4}
      synthetic:
        type: object
        additionalProperties: false
        default: {}
        properties:
          seed: {type: integer, minimum: 0, default: 4034}
          n_segments: {type: integer, minimum: 2, default: 111}
          duration_s: {type: number, exclusiveMinimum: 0, default: 60.0}
          ts_ms: {type: number, exclusiveMinimum: 0, default: 0.244}
          novel_line_hz: {type: number, exclusiveMinimum: 0, default: 67.7}
          novel_line_segments: {type: array, items: {type: integer, minimum: 0}, default: [27, 28, 29, 64, 65, 93]}
          novel_line_onset_s: {type: ["number", "null"], minimum: 0, default: null}
          mode_scale: {type: number, exclusiveMinimum: 0, default: 1.0}
          scale: {type: number, exclusiveMinimum: 0, default: 1.0}
          offset: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [0.0, 0.0]}
          units: {type: string, minLength: 1, default: um}
          bandlimit: {type: ["number", "null"], exclusiveMinimum: 0, maximum: 1, default: null}
          sensor_noise: {type: number, minimum: 0, default: 1.0}
  model:
    type: object
    additionalProperties: false
    default: {}
    properties:
      window: {type: integer, minimum: 2, default: 2000}
      patch: {type: integer, minimum: 1, default: 100}
      d_model: {type: integer, minimum: 1, default: 256}
      hidden: {type: array, items: {type: integer, minimum: 1}, minItems: 1, default: [512, 128]}
      horizon: {type: integer, minimum: 1, default: 5}
      epochs: {type: integer, minimum: 0, default: 0}
      batch_size: {type: integer, minimum: 1, default: 256}
      lr: {type: number, exclusiveMinimum: 0, default: 0.001}
      lr_schedule: {type: string, enum: [constant, cosine], default: cosine}
      init: {type: string, enum: [random, linear], default: linear}
      init_orders: {type: array, items: {type: integer, minimum: 1}, minItems: 1, default: [8, 16, 32, 64, 128, 256, 512]}
      init_ridge: {type: number, minimum: 0, default: 1.0e-6}
      finetune_lr: {type: number, exclusiveMinimum: 0, default: 1.0e-5}
      val_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.2}
      seed: {type: integer, minimum: 0, default: 0}
      trainer: {type: string, enum: [fast, plain], default: fast}
      chunk: {type: integer, minimum: 1, default: 1024}
      device: {type: string, enum: [auto, cpu, cuda], default: auto}
      threads: {type: integer, minimum: 1, default: 2}
  predictors:
    type: array
    items: {type: string, enum: [persistence, linear, patchmlp, patchmlp_retrained]}
    uniqueItems: true
    minItems: 1
    default: [persistence, linear, patchmlp]
  retrain:
    description: the paper's retrain policy (predictor patchmlp_retrained)
    type: object
    additionalProperties: false
    default: {}
    properties:
      epochs: {type: integer, minimum: 1, default: 5}
      lr: {type: number, exclusiveMinimum: 0, default: 2.0e-4}
  controllers:
    description: controllers beyond the traditional PID and the predictive PIDs (names of control.registry.FACTORIES)
    type: array
    items: {type: string, pattern: "^[a-z][a-z0-9_]*$"}
    uniqueItems: true
    default: [feedforward, feedforward_adaptive, linear_adaptive, supervised, lqg]
  linear:
    type: object
    additionalProperties: false
    default: {}
    properties:
      orders: {type: array, items: {type: integer, minimum: 1}, minItems: 1, default: [8, 16, 32, 64, 128, 256]}
      ridge: {type: number, minimum: 0, default: 1.0e-6}
  control:
    type: object
    additionalProperties: false
    default: {}
    properties:
      mirror:
        type: object
        additionalProperties: false
        default: {}
        properties:
          f_hz: {type: number, exclusiveMinimum: 0, default: 200.0}
          zeta: {type: number, exclusiveMinimum: 0, default: 0.35}
      sensing: {type: string, enum: [upstream, downstream], default: upstream}
      servo_gains: {type: string, enum: [sensing, upstream], default: sensing}
      noise:
        type: object
        additionalProperties: false
        default: {}
        properties:
          level: {type: number, minimum: 0, default: 0.0}
          floor: {type: boolean, default: false}
          floor_band: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.8}
          seed: {type: integer, minimum: 0, default: 0}
      mirror_error:
        type: object
        additionalProperties: false
        default: {}
        properties:
          f_pct: {type: number, exclusiveMinimum: -100, default: 0.0}
          zeta_pct: {type: number, exclusiveMinimum: -100, default: 0.0}
      mirror_readback: {type: boolean, default: false}
      readback:
        type: object
        additionalProperties: false
        default: {}
        properties:
          noise: {type: number, minimum: 0, default: 0.0}
          seed: {type: integer, minimum: 0, default: 0}
          dropout_start_s: {type: number, minimum: 0, default: 0.0}
          dropout_s: {type: number, minimum: 0, default: 0.0}
      relaxation:
        type: object
        additionalProperties: false
        default: {}
        properties:
          tol: {type: number, exclusiveMinimum: 0, default: 1.0e-5}
          max_iter: {type: integer, minimum: 1, default: 30}
      delay_ms: {type: number, minimum: 0, default: 0.6}
      model_latency_ms: {type: number, minimum: 0, default: 0.3}
      use_measured_latency: {type: boolean, default: false}
      lead: {type: integer, default: 0}
      pid:
        type: object
        additionalProperties: false
        default: {}
        properties:
          tune: {type: boolean, default: true}
          kp: {type: number, default: 0.5}
          ki: {type: number, default: 0.05}
          kd: {type: number, default: 0.0}
          min_stability_margin: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.5}
          tune_skip_s: {type: number, minimum: 0, default: 0.05}
          starts: {type: integer, minimum: 1, default: 3}
          maxiter: {type: integer, minimum: 1, default: 200}
          max_pole_radius: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.9999}
      feedforward:
        type: object
        additionalProperties: false
        default: {}
        properties:
          taps: {type: integer, minimum: 1, default: 64}
          ridge: {type: number, minimum: 0, default: 1.0e-6}
          mismatch_pct: {type: array, items: {type: number}, default: [-10, -5, 5, 10]}
          sensitivity_fit_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.8}
  realism:
    type: object
    additionalProperties: false
    default: {}
    properties:
      sensing: {type: array, items: {type: string, enum: [upstream, downstream]}, minItems: 1, uniqueItems: true, default: [downstream]}
      noise_levels:
        type: array
        minItems: 1
        items: {anyOf: [{type: number, minimum: 0}, {type: string, enum: [floor]}]}
        default: [0.0, floor]
      mirror_error_pct: {type: array, items: {type: number, exclusiveMinimum: -100}, minItems: 1, default: [0, -10, 10]}
      segments: {type: integer, minimum: 1, default: 3}
      duration_s: {type: ["number", "null"], exclusiveMinimum: 0, default: 5.0}
      controllers: {type: ["array", "null"], items: {type: string, pattern: "^[a-z][a-z0-9_]*$"}, uniqueItems: true, default: [feedforward]}
      readback:
        type: ["array", "null"]
        minItems: 1
        items: {anyOf: [{type: boolean}, {type: number, minimum: 0}]}
        default: null
  metrics:
    type: object
    additionalProperties: false
    default: {}
    properties:
      fwhm_bins: {type: integer, minimum: 3, default: 200}
      paper_controller: {type: string, default: patchmlp}
  diagnostics:
    type: object
    additionalProperties: false
    default: {}
    properties:
      nperseg: {type: integer, minimum: 16, default: 8192}
      fmax_hz: {type: number, exclusiveMinimum: 0, default: 300.0}
      excess_db: {type: number, minimum: 0, default: 10.0}
      prominence_db: {type: number, minimum: 0, default: 6.0}
      line_hz: {type: [number, "null"], exclusiveMinimum: 0, default: null}
      line_tol_hz: {type: number, exclusiveMinimum: 0, default: 1.0}
  figures:
    type: object
    additionalProperties: false
    default: {}
    properties:
      showcase_after_min: {type: number, minimum: 0, default: 135}
  record:
    type: object
    additionalProperties: false
    default: {}
    properties:
      segments: {type: array, items: {type: string}, default: [train, showcase, degraded]}
      decimate: {type: integer, minimum: 1, default: 4}
  workflow:
    type: object
    additionalProperties: false
    default: {}
    properties:
      segments_per_job: {type: integer, minimum: 1, default: 28}
  sweep:
    type: object
    additionalProperties: false
    default: {}
    properties:
      table: {type: string, default: config/sweep.tsv}
      metric: {type: string, enum: [rms, p2v, fwhm], default: rms}
  control_learning:
    type: object
    additionalProperties: false
    default: {}
    $defs: &cl_train
      epochs: {type: integer, minimum: 0}
      lr: {type: number, exclusiveMinimum: 0}
      lr_schedule: {type: string, enum: [constant, cosine]}
      chunk: {type: integer, minimum: 1}
      max_seconds: {type: number, minimum: 0}
      seed: {type: integer, minimum: 0}
    properties:
      epochs: {type: integer, minimum: 0, default: 10}
      lr: {type: number, exclusiveMinimum: 0, default: 1.0e-5}
      lr_schedule: {type: string, enum: [constant, cosine], default: cosine}
      chunk: {type: integer, minimum: 1, default: 1024}
      max_seconds: {type: number, minimum: 0, default: 60}
      seed: {type: integer, minimum: 0, default: 0}
      response_tol: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 1.0e-6}
      warm_taps: {type: integer, minimum: 1, default: 512}
      inference: {type: string, enum: [fast, plain], default: fast}
      feedforward:
        type: object
        additionalProperties: false
        default: {}
        properties: *cl_train
      forecaster:
        type: object
        additionalProperties: false
        default: {}
        properties: *cl_train
      robust:
        type: object
        additionalProperties: false
        default: {}
        properties:
          spread_pct: {type: number, minimum: 0, exclusiveMaximum: 100, default: 10}
          n_draws: {type: integer, minimum: 1, default: 8}
          seed: {type: integer, minimum: 0, default: 0}
          sensitivity_pct: {type: array, items: {type: number}, default: [-20, -10, -5, 5, 10, 20]}
  adaptive:
    type: object
    additionalProperties: false
    default: {}
    properties:
      feedforward:
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: true}
          mode: {type: string, enum: [block, rls], default: block}
          memory_ms: {type: number, exclusiveMinimum: 0, default: 1000.0}
          block: {type: integer, minimum: 1, default: 256}
          blend: {type: number, exclusiveMinimum: 0, maximum: 1, default: 1.0}
          prior_samples: {type: number, minimum: 0, default: 4096}
          anchor: {type: number, minimum: 0, default: 0.0}
          max_condition: {type: number, exclusiveMinimum: 1, default: 1.0e+12}
          holdout: {type: integer, minimum: 0, default: 64}
          trust: {type: number, exclusiveMinimum: 0, default: 3.0}
          crossfade: {type: integer, minimum: 0, default: 32}
          intercept: {type: boolean, default: true}
      linear:
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: true}
          mode: {type: string, enum: [block, rls], default: block}
          memory_ms: {type: number, exclusiveMinimum: 0, default: 1000.0}
          block: {type: integer, minimum: 1, default: 256}
          blend: {type: number, exclusiveMinimum: 0, maximum: 1, default: 1.0}
          prior_samples: {type: number, minimum: 0, default: 4096}
          anchor: {type: number, minimum: 0, default: 0.0}
          max_condition: {type: number, exclusiveMinimum: 1, default: 1.0e+12}
          holdout: {type: integer, minimum: 0, default: 64}
          trust: {type: number, exclusiveMinimum: 0, default: 3.0}
          crossfade: {type: integer, minimum: 0, default: 32}
          max_order: {type: integer, minimum: 1, default: 32}
          objective: {type: string, enum: [residual, forecast], default: residual}
  supervisor:
    type: object
    additionalProperties: false
    default: {}
    properties:
      learned: {type: string, pattern: "^[a-z][a-z0-9_]*$", default: feedforward_adaptive}
      window_ms: {type: number, exclusiveMinimum: 0, default: 50.0}
      ratio: {type: number, minimum: 1, default: 1.2}
      dwell_ms: {type: number, minimum: 0, default: 100.0}
      blend_ms: {type: number, minimum: 0, default: 10.0}
      fallback_hold_ms: {type: number, minimum: 0, default: 0.0}
      guard: {type: number, exclusiveMinimum: 0, default: 10.0}
      guard_window_ms: {type: number, exclusiveMinimum: 0, default: 250.0}
      guard_hold_ms: {type: number, minimum: 0, default: 250.0}
      peaks: {type: boolean, default: true}
      saturation_ms: {type: number, minimum: 0, default: 10.0}
      saturation_window_ms: {type: number, exclusiveMinimum: 0, default: 50.0}
      fault_hold_ms: {type: ["number", "null"], minimum: 0, default: 0.0}
  identification:
    type: object
    additionalProperties: false
    default: {}
    properties:
      identify_s: {type: number, exclusiveMinimum: 0, default: 1.0}
  lqg:
    type: object
    additionalProperties: false
    default: {}
    properties:
      max_modes: {type: integer, minimum: 0, default: 8}
      peak_db: {type: number, exclusiveMinimum: 0, default: 10.0}
      nperseg: {type: integer, minimum: 64, default: 16384}
      median_hz: {type: number, exclusiveMinimum: 0, default: 20.0}
      background_order: {type: integer, minimum: 0, default: 8}
      measurement_noise: {type: number, exclusiveMinimum: 0, default: 1.0e-3}
      control_weight: {type: number, exclusiveMinimum: 0, default: 1.0e-6}
      adaptive:
        type: object
        additionalProperties: false
        default: {}
        properties:
          period_s: {type: number, exclusiveMinimum: 0, default: 10.0}
          window_s: {type: number, exclusiveMinimum: 0, default: 20.0}
          check_s: {type: number, exclusiveMinimum: 0, default: 1.0}
          holdout_s: {type: number, exclusiveMinimum: 0, default: 1.0}
          crossfade_ms: {type: number, minimum: 0, default: 20.0}
          line_tol_hz: {type: number, exclusiveMinimum: 0, default: 2.0}
  bound:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      order: {type: integer, minimum: 1, default: 512}
      tolerance: {type: number, minimum: 0, default: 0.02}
  actuator:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled: {type: boolean, default: false}
      stroke: {type: ["number", "null"], exclusiveMinimum: 0, default: 100.0}
      slew_per_ms: {type: ["number", "null"], exclusiveMinimum: 0, default: 1000.0}
      dac_bits: {type: integer, minimum: 0, maximum: 32, default: 16}
      anti_windup: {type: boolean, default: true}
      centre: {type: string, enum: [mean, start], default: mean}
      saturation_feedback: {type: boolean, default: true}
  faults:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled: {type: boolean, default: false}
      inject:
        type: array
        default:
          - {kind: missing, start_s: 1.0, duration_ms: 200.0, rate: 0.2}
          - {kind: stale, start_s: 1.0, duration_ms: 200.0, rate: 0.2}
          - {kind: outlier, start_s: 1.0, duration_ms: 0.0, magnitude: 5.0}
          - {kind: blackout, start_s: 1.0, duration_ms: 30.0}
          - {kind: step, start_s: 1.0, duration_ms: 200.0, magnitude: 0.5}
          - {kind: stuck, start_s: 1.0, duration_ms: 20.0}
        items:
          type: object
          additionalProperties: false
          required: [kind, start_s, duration_ms]
          properties:
            kind: {type: string, enum: [missing, stale, outlier, blackout, step, stuck, readback_dropout]}
            start_s: {type: number, minimum: 0}
            duration_ms: {type: number, minimum: 0}
            magnitude: {type: number, default: 1.0}
            rate: {type: number, exclusiveMinimum: 0, maximum: 1, default: 1.0}
            seed: {type: integer, default: 0}
      detector:
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: true}
          stale: {type: boolean, default: true}
          outlier_sigma: {type: number, exclusiveMinimum: 0, default: 8.0}
          memory_ms: {type: number, exclusiveMinimum: 0, default: 50.0}
          max_reject_ms: {type: number, minimum: 0, default: 2.0}
      segments: {type: integer, minimum: 1, default: 2}
      duration_s: {type: ["number", "null"], exclusiveMinimum: 0, default: 3.0}
      after_ms: {type: number, minimum: 0, default: 100.0}
      recovery_tol: {type: number, exclusiveMinimum: 0, default: 0.1}
      recovery_window_ms: {type: number, exclusiveMinimum: 0, default: 10.0}
      controllers: {type: ["array", "null"], items: {type: string}, default: [feedforward]}
      windup:
        type: object
        additionalProperties: false
        default: {}
        properties:
          stroke_p2v: {type: number, exclusiveMinimum: 0, default: 1.5}
          step_p2v: {type: number, default: 2.0}
          hold_ms: {type: number, exclusiveMinimum: 0, default: 200.0}
          start_s: {type: number, minimum: 0, default: 1.0}

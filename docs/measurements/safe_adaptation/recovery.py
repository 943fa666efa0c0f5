"""Recovery after a new line's onset, safety off vs on (issue 18 done-when: within 2x of today's).

The variant of docs/measurements/adaptive/final.py (v1: seed 7, a 175 Hz line from t = 20 s in
segments 3 and 4, 60 s minutes), and its band-limited noise-free twin (bandlimit 0.25,
sensor_noise 0; the line at 175 Hz lies inside the pass band of 512 Hz). feedforward_adaptive
with the schema's settings ('on') and with the safety steps off ('off' = the code path before
issue 18). Recovery: adaptive.recovery_time_ms (50 ms window, 1 s hold, against the PID).
"""
import dataclasses
import json
import sys

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.control import TimingModel, fit_feedforward, mirror_tf, tune_pid
from predictive_pointing.control.adaptive import AdaptiveFeedforward, recovery_time_ms, settings_from_config
from predictive_pointing.control.controllers import Feedforward, Loop, TraditionalPID
from predictive_pointing.data import synthetic as syn

cfg = load_config(None)
OFF = dict(max_condition=float("inf"), holdout=0, trust=float("inf"), crossfade=0)
V = 4000
for name, extra in (("v1_175hz_onset20", {}), ("v1_bandlimited", dict(bandlimit=0.25, sensor_noise=0.0))):
    p = syn.SyntheticParams(n_segments=30, novel_line_segments=[3, 4], seed=7, novel_line_hz=175.0,
                            novel_line_onset_s=20.0, **extra)
    ts = p.ts_s
    train = syn.generate_segment(p, 0).xy
    timing = TimingModel(ts)
    G = mirror_tf(200.0, 0.35, ts)
    loop = Loop(ts=ts, timing=timing, mirror=G, gains=tune_pid(train, ts, G, timing, valid_from=2000).gains)
    fir = fit_feedforward(train, G, timing.latency_samples, taps=64, ridge=1e-6)
    onset = int(round(20.0 / ts))
    for number in (3, 4):
        xy = syn.generate_segment(p, number).xy
        rp = TraditionalPID().run(xy, loop, {}).residual(xy)
        raw = np.std(xy[:, V:], axis=1)
        rows = {"static": Feedforward(fir).run(xy, loop, {})}
        for label in ("off", "on"):
            s = settings_from_config(cfg, "feedforward")
            if label == "off":
                s = dataclasses.replace(s, **OFF)
            rows[label] = AdaptiveFeedforward(fir, s, True).run(xy, loop, {})
        for label, res in rows.items():
            r = res.residual(xy)
            print(json.dumps(dict(variant=name, segment=number, ff=label,
                                  recovery_ms=recovery_time_ms(r, rp, onset, ts, 50.0, 1000.0),
                                  rms_gain=[round(float(v), 4) for v in np.std(r[:, V:], axis=1) / raw],
                                  p2v_gain=[round(float(v), 4) for v in np.ptp(r[:, V:], axis=1) / np.ptp(xy[:, V:], axis=1)])),
                  flush=True)

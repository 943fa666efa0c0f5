"""Twin variants for issue 9 experiments (not in the repo)."""
import dataclasses, time
import numpy as np
from predictive_pointing.data import synthetic as syn
from predictive_pointing.control import fit_feedforward, mirror_tf, tune_pid, TimingModel, PIDGains
from predictive_pointing.control.controllers import Loop, TraditionalPID, Feedforward, PredictivePID
from predictive_pointing.forecast.linear import LinearForecaster

def variant(seed=7, line_hz=40.0, duration_s=60.0, onset_s=None, number=3, ts_ms=0.244):
    p = syn.SyntheticParams(seed=seed, n_segments=6, duration_s=duration_s, ts_ms=ts_ms, novel_line_hz=line_hz,
                            novel_line_segments=[3, 4])
    train = syn.generate_segment(p, 0).xy
    ordinary = syn.generate_segment(p, 1).xy
    withline = syn.generate_segment(p, number).xy
    if onset_s is not None:
        p0 = dataclasses.replace(p, novel_line_segments=[])
        base = syn.generate_segment(p0, number).xy
        line = withline - base
        k0 = int(round(onset_s / p.ts_s))
        line[:, :k0] = 0.0
        withline = base + line
    return p.ts_s, train, ordinary, withline

def setup(ts, train, taps=64):
    timing = TimingModel(ts)
    G = mirror_tf(200.0, 0.35, ts)
    pr = tune_pid(train, ts, G, timing, valid_from=2000)
    loop = Loop(ts=ts, timing=timing, mirror=G, gains=pr.gains)
    fir = fit_feedforward(train, G, timing.latency_samples, taps=taps, ridge=1e-6)
    lin = LinearForecaster(5).fit(train, ts)
    return loop, fir, lin

def rms(r, v):
    r = r[:, v:]
    return np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True))**2, axis=1))

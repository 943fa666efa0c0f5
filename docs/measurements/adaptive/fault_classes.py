"""Every fault kind of faults.inject on the signal classes (tests/helpers/signal_classes.py), ideal mirror: per class,
kind and controller the residual's worst |sample - median| over the raw segment's P2V (the invariant: <= 1), and the
residual RMS over the fault window + 100 ms against the PID's (max over axes). From the repository root:
python docs/measurements/adaptive/fault_classes.py [class ...]"""
import sys
from dataclasses import replace

import numpy as np

sys.path.insert(0, "tests/helpers")
from signal_classes import make  # noqa: E402

from predictive_pointing.config import load_config
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control import faults as F
from predictive_pointing.control.adaptive import AdaptiveFeedforward, AdaptiveLinearForecaster, AdaptiveLinearPID, settings_from_config
from predictive_pointing.control.controllers import Feedforward, Loop, PredictivePID, TraditionalPID, simulate_controllers
from predictive_pointing.forecast.linear import LinearForecaster

cfg = load_config(None)
classes = sys.argv[1:] or ["bandlimited", "twin"]
for name in classes:
    s = make(name, duration_s=4.0)
    ts = s.ts
    G = mirror_tf(200.0, 0.35, ts)
    loop = Loop(ts=ts, timing=TimingModel(ts), mirror=G, gains=PIDGains(0.5, 0.23, 2.4e-4))
    fir = fit_feedforward(s.train, G, loop.timing.latency_samples, taps=64, ridge=1e-6)
    lin = LinearForecaster(5, orders=(32, 64)).fit(s.train, ts)
    la = cfg["adaptive"]["linear"]
    ctrls = [TraditionalPID(), PredictivePID("linear", lin, warmup=lin.warmup), Feedforward(fir),
             AdaptiveFeedforward.from_config(fir, cfg),
             AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings_from_config(cfg, "linear"), la["max_order"], ts,
                                                        la["objective"]), warmup=lin.warmup)]
    xy = s.test
    for item in [{"kind": "outlier", "start_s": 2.0, "duration_ms": 0.0, "magnitude": 0.0}] + cfg["faults"]["inject"]:  # the faults study's set (config.yaml), at 2 s
        spec = F.FaultSpec.from_dict({**item, "start_s": 2.0})
        kind = spec.kind if spec.magnitude or spec.kind != "outlier" else "none"  # none: an outlier of 0 (clean)
        fr = F.inject(xy, [spec], ts)
        lp = replace(loop, measured=fr.measured, valid=fr.valid, detector=F.Detector())
        sim = simulate_controllers(fr.truth, lp, ctrls)
        a, b = fr.windows[0][1:]
        b2 = min(b + int(round(0.1 / ts)), xy.shape[1])
        v0 = sim.valid_from
        raw = fr.truth[:, v0:]
        p2v = np.ptp(raw, axis=1)
        pid = sim.results["traditional"].residual(fr.truth)[:, a:b2].std(axis=1)
        line = []
        for c in ("linear", "feedforward", "feedforward_adaptive", "linear_adaptive"):
            r = sim.results[c].residual(fr.truth)[:, v0:]
            worst = np.max(np.abs(r - np.median(r, axis=1, keepdims=True)).max(axis=1) / p2v)
            ratio = np.max(sim.results[c].residual(fr.truth)[:, a:b2].std(axis=1) / pid)
            line.append(f"{c} peak/P2V {worst:.3g} rms/PID {ratio:.3g}")
        print(f"{name:11s} {kind:8s} PID rms {np.round(pid, 3)} | " + " | ".join(line), flush=True)

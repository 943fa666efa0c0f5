"""linear_adaptive's bridging forecast over the span before the gaps (default) or over the whole prefix from sample 0
(s0 = 0) or with the offline (static) linear forecast, under the faults study's flagged faults on the band-limited and twin classes (4 s, at 2 s), ideal mirror:
residual RMS over the fault window + 100 ms, per axis. python docs/measurements/adaptive/bridge_prefix.py"""
import sys
from dataclasses import replace

import numpy as np

sys.path.insert(0, "tests/helpers")
from signal_classes import make  # noqa: E402

from predictive_pointing.config import load_config
from predictive_pointing.control import PIDGains, TimingModel, mirror_tf
from predictive_pointing.control import faults as F
from predictive_pointing.control.adaptive import AdaptiveLinearForecaster, AdaptiveLinearPID, settings_from_config
from predictive_pointing.control.controllers import Loop, PredictivePID, TraditionalPID, simulate_controllers
from predictive_pointing.forecast.linear import LinearForecaster

cfg = load_config(None)
for name in ("bandlimited", "twin"):
    s = make(name, duration_s=4.0)
    G = mirror_tf(200.0, 0.35, s.ts)
    loop = Loop(ts=s.ts, timing=TimingModel(s.ts), mirror=G, gains=PIDGains(0.5, 0.23, 2.4e-4))
    lin = LinearForecaster(5, orders=(32, 64)).fit(s.train, s.ts)
    la = cfg["adaptive"]["linear"]
    for item in cfg["faults"]["inject"]:
        fr = F.inject(s.test, [F.FaultSpec.from_dict({**item, "start_s": 2.0})], s.ts)
        lp = replace(loop, measured=fr.measured, valid=fr.valid, detector=F.Detector())
        a, b = fr.windows[0][1:]
        b += int(round(0.1 / s.ts))
        out = []
        for variant in ("span", "prefix", "static"):
            fc = AdaptiveLinearForecaster(lin, settings_from_config(cfg, "linear"), la["max_order"], s.ts, la["objective"])
            if variant == "prefix":
                fc.__class__ = type("Prefix", (AdaptiveLinearForecaster,), {"warmup": 10**9})  # bridged: s0 = 0
            ctrl = AdaptiveLinearPID(fc, warmup=lin.warmup)
            if variant == "static":  # bridge with the offline linear forecast
                ctrl.bridged = lambda xy, valid, c=ctrl: PredictivePID.bridged(PredictivePID("linear", lin), xy, valid)
            sim = simulate_controllers(fr.truth, lp, [TraditionalPID(), ctrl])
            out.append(sim.results["linear_adaptive"].residual(fr.truth)[:, a:b].std(axis=1))
        pid = sim.results["traditional"].residual(fr.truth)[:, a:b].std(axis=1)
        print(f"{name:11s} {item['kind']:8s} PID {np.round(pid, 3)} span {np.round(out[0], 3)} prefix {np.round(out[1], 3)} static {np.round(out[2], 3)}",
              flush=True)

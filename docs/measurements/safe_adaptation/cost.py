"""CPU cost per 60 s segment (both axes) of the adaptive controllers and the supervisor, safety on vs off.

Usage: OPENBLAS_NUM_THREADS=1 python cost.py   (process CPU time, best of 3, default twin segment 2
and its band-limited noise-free twin; 'off' = max_condition inf, holdout 0, trust inf, crossfade 0,
supervisor guard inf and peaks false: the code path of before issue 18)
"""
import dataclasses
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2] / "tests" / "helpers"))
import signal_classes as sc  # noqa: E402

from predictive_pointing.config import load_config  # noqa: E402
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf  # noqa: E402
from predictive_pointing.control.adaptive import (AdaptiveFeedforward, AdaptiveLinearForecaster,  # noqa: E402
                                                  AdaptiveLinearPID, settings_from_config)
from predictive_pointing.control.controllers import Loop, TraditionalPID  # noqa: E402
from predictive_pointing.control.supervisor import Supervisor  # noqa: E402
from predictive_pointing.forecast.linear import LinearForecaster  # noqa: E402

cfg = load_config(None)
OFF = dict(max_condition=float("inf"), holdout=0, trust=float("inf"), crossfade=0)
for cls in ("twin", "bandlimited"):
    s = sc.make(cls, duration_s=60.0, number=2)
    ts = s.ts
    G = mirror_tf(200.0, 0.35, ts)
    loop = Loop(ts=ts, timing=TimingModel(ts), mirror=G, gains=PIDGains(0.5, 0.23, 2.4e-4))
    fir = fit_feedforward(s.train, G, loop.timing.latency_samples, taps=64, ridge=1e-6)
    lin = LinearForecaster(5).fit(s.train, ts)
    la = cfg["adaptive"]["linear"]
    sv = cfg["supervisor"]
    for label in ("off", "on"):
        ff_s = settings_from_config(cfg, "feedforward")
        li_s = settings_from_config(cfg, "linear")
        if label == "off":
            ff_s, li_s = dataclasses.replace(ff_s, **OFF), dataclasses.replace(li_s, **OFF)
        guard = dict(guard=float("inf"), peaks=False) if label == "off" else {}
        ctrls = [TraditionalPID(), AdaptiveFeedforward(fir, ff_s, True),
                 AdaptiveLinearPID(AdaptiveLinearForecaster(lin, li_s, la["max_order"], ts, la["objective"]),
                                   warmup=lin.warmup),
                 Supervisor(sv["learned"], sv["window_ms"], sv["ratio"], sv["dwell_ms"], sv["blend_ms"],
                            sv["fallback_hold_ms"], **guard)]
        done, best = {}, {}
        for c in ctrls:
            for _ in range(3):
                t0 = time.process_time()
                res = c.run(s.test, loop, done)
                best[c.name] = min(best.get(c.name, 1e9), time.process_time() - t0)
            done[c.name] = res
        print(cls, label, {k: round(v, 3) for k, v in best.items()}, flush=True)

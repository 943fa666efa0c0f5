"""Issue 18: every default controller on every signal class (60 s minutes), before vs after the safe refits.

Usage: python measure.py LABEL [DURATION_S [CLASSES]]   (writes LABEL.csv next to this file; CLASSES
comma-separated, default all)

Signal classes: tests/helpers/signal_classes.py (twin, bandlimited, transient, line_onset, units),
two test minutes each (segments 2 and 3 of seed 5; line_onset: 97 Hz line from mid-minute).
Controllers as the default config builds them (schema defaults; feedforward_identified with
mirror readback). Per controller, class, minute and axis: RMS and P2V gain (residual / raw),
counted from sample V = 4000, the max |residual| / raw P2V, and the process CPU seconds of run();
on line_onset the recovery time after the onset (adaptive.recovery_time_ms, 50 ms window, 1 s hold,
against the traditional PID, as docs/measurements/adaptive/final.py).
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2] / "tests" / "helpers"))
import signal_classes as sc  # noqa: E402

from predictive_pointing.config import load_config  # noqa: E402
from predictive_pointing.control import TimingModel, fit_feedforward, mirror_tf, tune_pid  # noqa: E402
from predictive_pointing.control.adaptive import (AdaptiveFeedforward, AdaptiveLinearForecaster,  # noqa: E402
                                                  AdaptiveLinearPID, recovery_time_ms, settings_from_config)
from predictive_pointing.control.controllers import Feedforward, Loop, PredictivePID, TraditionalPID  # noqa: E402
from predictive_pointing.control.mirror_id import IdentifiedFeedforward  # noqa: E402
from predictive_pointing.control.registry import FACTORIES, _load_plugins  # noqa: E402
from predictive_pointing.forecast.linear import LinearForecaster  # noqa: E402

_load_plugins()
label = sys.argv[1]
duration = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
classes = sys.argv[3].split(",") if len(sys.argv) > 3 else sc.CLASSES
cfg = load_config(None)
cfg["control"]["mirror_readback"] = True
V = 4000
rows = []
for cls in classes:
    for number in (2, 3):
        s = sc.make(cls, duration_s=duration, number=number)
        ts = s.ts
        timing = TimingModel(ts)
        G = mirror_tf(200.0, 0.35, ts)
        pr = tune_pid(s.train, ts, G, timing, valid_from=2000)
        loop = Loop(ts=ts, timing=timing, mirror=G, gains=pr.gains, mirror_readback=True)
        fir = fit_feedforward(s.train, G, timing.latency_samples, taps=64, ridge=1e-6)
        lin = LinearForecaster(5).fit(s.train, ts)
        warm = 2004
        ffa = AdaptiveFeedforward.from_config(fir, cfg)
        la = cfg["adaptive"]["linear"]
        ctrls = [TraditionalPID(), Feedforward(fir), PredictivePID("linear", lin, warmup=warm), ffa,
                 AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings_from_config(cfg, "linear"), la["max_order"],
                                                            ts, la["objective"]), warmup=warm),
                 IdentifiedFeedforward.from_config(AdaptiveFeedforward.from_config(fir, cfg), cfg, 200.0, 0.35),
                 FACTORIES["supervised"](cfg, None, loop)]
        done, cpu = {}, {}
        for c in ctrls:
            c0 = time.process_time()
            done[c.name] = c.run(s.test, loop, done)
            cpu[c.name] = time.process_time() - c0
        xy = s.test
        raw_rms, raw_p2v = sc.rms(xy[:, V:]), sc.p2v(xy[:, V:])
        rp = done["traditional"].residual(xy)
        for name, res in done.items():
            r = res.residual(xy)[:, V:]
            ev = res.events
            row = dict(label=label, cls=cls, segment=number, controller=name, cpu_s=round(cpu[name], 3),
                       events=0 if ev is None else len(ev))
            if ev is not None and len(ev) and "event" in ev:
                for k, v in ev["event"].value_counts().items():
                    row[f"ev_{k}"] = int(v)
            if s.onset is not None and cls == "line_onset":
                row["recovery_ms"] = recovery_time_ms(res.residual(xy), rp, s.onset, ts, 50.0, 1000.0)
            for ax, a in enumerate("xy"):
                row[f"rms_gain_{a}"] = float(sc.rms(r)[ax] / raw_rms[ax])
                row[f"p2v_gain_{a}"] = float(sc.p2v(r)[ax] / raw_p2v[ax])
                row[f"peak_over_p2v_{a}"] = float(np.abs(r[ax] - np.median(r[ax])).max() / raw_p2v[ax])
            rows.append(row)
            print(json.dumps(row), flush=True)
pd.DataFrame(rows).to_csv(HERE / f"{label}.csv", index=False)

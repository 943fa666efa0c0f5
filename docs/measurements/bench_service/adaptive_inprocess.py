"""The time-varying bundles in one process (no socket) on the 60 s test minute: per-step compute on the
refit samples vs the others, the refits' outcomes and the supervisor's switches (issue 21).

    OPENBLAS_NUM_THREADS=1 nice python docs/measurements/bench_service/adaptive_inprocess.py \\
        > docs/measurements/bench_service/adaptive_inprocess.log

Needs ``results/quick/export_adaptive`` (see ``measure.py``). Wall time per ``step`` (perf_counter).
"""

import dataclasses
import os
import time
from collections import Counter
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.data import synthetic as syn
from predictive_pointing.deploy import runtime

cfg = load_config("docs/measurements/bench_service/quick_adaptive.yaml")
params = dataclasses.replace(syn.SyntheticParams.from_config(cfg["data"]["synthetic"]), duration_s=60.0)
xy = syn.generate_segment(params, 2).xy
ts_ms = 1e3 * float(params.ts_s)
print(f"minute: {xy.shape[1]} samples; load average at start {os.getloadavg()}; cpus {os.cpu_count()}")
for name in ["feedforward_adaptive", "supervised"]:
    c = runtime.load_controller(Path("results/quick/export_adaptive") / name)
    c.reset()
    t = np.empty(xy.shape[1])
    xs, ys = xy[0].tolist(), xy[1].tolist()
    clock = time.perf_counter
    for k in range(xy.shape[1]):
        t0 = clock()
        c.step(xs[k], ys[k])
        t[k] = clock() - t0
    log = c.ff.log
    refit = np.zeros(xy.shape[1], dtype=bool)
    refit[[e["sample"] - c.ff.lag for e in log]] = True  # the sample whose step ran the refit
    q = lambda a: " / ".join(f"{1e3 * v:.3f}" for v in np.percentile(a, [50, 99, 99.9]))  # noqa: E731
    print(f"{name}: all steps p50/p99/p99.9 {q(t)} ms; over Ts {int((t > ts_ms * 1e-3).sum())}")
    print(f"  without the {int(refit.sum())} refit steps: {q(t[~refit])} ms; over Ts {int((t[~refit] > ts_ms * 1e-3).sum())}")
    print(f"  refit steps (both axes): {q(t[refit])} ms")
    acc = sum(e["accepted"] for e in log)
    print(f"  refits (per axis): {len(log)}, accepted {acc}, rejected {len(log) - acc}, "
          f"trust-bounded {sum(e['scale'] < 1 for e in log)}")
    if name == "supervised":
        print("  supervisor events:", dict(Counter((e["event"], e["axis"], e["to"]) for e in c.sup.events)))
print(f"load average at end {os.getloadavg()}")

"""linear_adaptive over the whole quick test minute, in one process: where the service and the batch differ.

    OPENBLAS_NUM_THREADS=1 python docs/measurements/bench/linear_adaptive_minute.py > linear_adaptive_minute.log

(after ``measure.py``, which exports ``results/quick/export_bench``). Prints the first sample where the
per-sample bundle and ``simulate_controllers`` differ by more than 1e-9, the refits around it and the
largest difference before it. Finding (this session): the last 6 samples of the minute, inside the
crossfade of the last refit (starting at 245,896 of 245,902): ``forgetting_ls`` crossfades a solution
that starts fewer than ``crossfade`` samples before the series end over the samples left
(``a = (i + 1) / (f + 1)`` with ``f = n - start``) instead of the first ``f`` of ``crossfade``, so the
batch's output there depends on the series length (not causal); the per-sample form ramps over
``crossfade``, as everywhere else.
"""

import dataclasses
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.data import synthetic as syn
from predictive_pointing.deploy import runtime
from predictive_pointing.deploy.replay import simulate_signal

cfg = load_config("config/quick.yaml")
res = Path("results/quick")
params = dataclasses.replace(syn.SyntheticParams.from_config(cfg["data"]["synthetic"]), duration_s=60.0)
seg = syn.generate_segment(params, 2)
xy, ts = seg.xy, seg.ts
want = simulate_signal(cfg, res, xy, ts, "linear_adaptive")
ctl = runtime.load_controller(res / "export_bench" / "linear_adaptive")
got = ctl.run(xy)
d = np.abs(got - want)
k = int(np.argmax(d.max(axis=0) > 1e-9)) if np.any(d > 1e-9) else xy.shape[1]
print(f"samples {xy.shape[1]}, refits {len(ctl.log)} ({sum(e['accepted'] for e in ctl.log)} accepted)")
print(f"first sample with |diff| > 1e-9: {k} (max there on {xy.shape[1] - k} samples: {d[:, k:].max() if k < xy.shape[1] else 0:.3g})")
print("refits starting within 300 samples:", [(e["sample"], e["accepted"]) for e in ctl.log if abs(e["sample"] - k) < 300])
print(f"max abs diff before it: {d[:, :k].max():.3g}, normwise rel {(d[:, :k].max(axis=1) / np.abs(want).max(axis=1)).max():.3g}")

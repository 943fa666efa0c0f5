"""Per-frame cost of the bench LQGController (both axes), all valid and with y invalid throughout (bridged).

    python docs/measurements/lqg/bench_cost.py   # this tree; PYTHONPATH=<old tree>/src for the code before

A design on the damped-modes helper (tests/helpers), a manifest built from it, 20 000 frames, the first
1000 left out. On the shared 2-core host the numbers move by 2x between runs (scheduling).
"""
import sys
import time
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests" / "helpers"))
from damped_modes import TS, modes
from predictive_pointing.control import lqg
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.deploy import runtime
print(runtime.__file__)
d = lqg.design(modes(60000, 0), TS, 4, mirror_tf(200.0, 0.35, TS), lqg.LQGSettings(nperseg=8192))
axes = [{"sos": ax.sos.tolist(), "mean": ax.model.mean,
         "state_space": {"A": ax.Ac.tolist(), "B": ax.Bc.reshape(-1, 1).tolist(), "C": ax.Cc.reshape(1, -1).tolist(), "D": [[ax.Dc]]}}
        for ax in d.axes]
m = {"controller": "lqg", "kind": "lqg", "sample_period_s": TS, "initial_state": "steady", "lqg": {"axes": axes, "dead_time_samples": 4}}
ctl = runtime.LQGController(m, Path("."))
xy = modes(20000, 3)
for valid in (None, (True, False)):
    ctl.reset(); ts = []
    for k in range(xy.shape[1]):
        t0 = time.perf_counter(); ctl.step(xy[0, k], xy[1, k], valid); ts.append(time.perf_counter() - t0)
    ts = np.array(ts[1000:]) * 1e6
    print(valid, f"p50 {np.percentile(ts,50):.1f} us, p99 {np.percentile(ts,99):.1f} us")

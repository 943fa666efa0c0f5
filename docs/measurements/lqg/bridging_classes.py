"""lqg bridging vs holding on the signal classes of tests/helpers/signal_classes.py (4 s minutes).

nice -n 10 python docs/measurements/lqg/bridging_classes.py > docs/measurements/lqg/bridging_classes.txt

Per class: the LQG designed on the class's training minute (nperseg 4096), a blackout of 5 / 30 ms or 20 %
dropped frames over 500 ms at 8 places of the test minute (evenly spaced from sample 2000), the ideal
mirror; residual RMS over the fault and the 100 ms after (root mean square over the places), per axis
x / y: holding (before), the pure Kalman predict step (level 0, no guard), the predict step with the level
(50 ms, no guard) and the shipped bridge (level and guard: a gap that starts while the innovations' 10 ms
mean square is above 9 x their 1 s one is held).
The transient class's 150 Hz burst (2.8-3.1 s, a disturbance no model here has) is one of the places of
its rows; "transient*" leaves the places whose window overlaps it out (the step at 1.6 s stays in).
"""
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests" / "helpers"))
import signal_classes as sc  # noqa: E402

from predictive_pointing.control import lqg  # noqa: E402
from predictive_pointing.control.controllers import Loop  # noqa: E402
from predictive_pointing.control.mirror import mirror_tf  # noqa: E402
from predictive_pointing.control.pid import PIDGains  # noqa: E402
from predictive_pointing.control.timing import TimingModel  # noqa: E402

TS = 0.000244
G = mirror_tf(200.0, 0.35, TS)
L = TimingModel(TS).latency_samples
base = Loop(ts=TS, timing=TimingModel(TS), gains=PIDGains(0.5, 0.23, 2.4e-4), mirror=G)
KEYS = ("hold", "pure", "level", "guard")
print(f"{'class':12s} {'fault':14s} {'hold':>15s} {'predict only':>15s} {'+ level 50 ms':>15s} {'+ guard':>15s}")
for name in sc.CLASSES:
    s = sc.make(name, duration_s=4.0)
    d = lqg.design(s.train, s.ts, L, G, lqg.LQGSettings(nperseg=4096))
    n = s.test.shape[1]
    after = int(0.1 / TS)
    for kind, ms in (("blackout", 5), ("blackout", 30), ("missing", 500)):
        w = int(ms * 1e-3 / TS)
        acc = dict.fromkeys(KEYS, 0.0)
        out = dict.fromkeys(KEYS, 0.0)  # transient: the places away from the burst
        burst = (int(2.8 / TS), int(3.1 / TS))
        m = 0
        places = np.linspace(2000, n - w - after - 1, 8).astype(int)
        for j, k0 in enumerate(places):
            valid = np.ones((2, n), bool)
            valid[:, k0:k0 + w] = False if kind == "blackout" else np.random.default_rng(j).random((2, w)) > 0.2
            held = np.vstack([s.test[i][np.maximum.accumulate(np.where(valid[i], np.arange(n), 0))] for i in (0, 1)])
            lp = replace(base, valid=valid)
            win = slice(k0, k0 + w + after)
            for key, c in (("hold", lqg.LQG(d, bridge=False)), ("pure", lqg.LQG(d, level_ms=0.0, guard=False)),
                           ("level", lqg.LQG(d, guard=False)), ("guard", lqg.LQG(d))):
                r = (s.test - c.run(held, lp, {}).mirror)[:, win]
                assert np.all(np.isfinite(r))
                acc[key] = acc[key] + np.mean(r ** 2, axis=1)
                if not (k0 + w + after > burst[0] and k0 < burst[1]):
                    out[key] = out[key] + np.mean(r ** 2, axis=1)
            m += not (k0 + w + after > burst[0] and k0 < burst[1])
        cells = ["{:.3f} / {:.3f}".format(*np.sqrt(acc[k] / len(places))) for k in KEYS]
        print(f"{name:12s} {kind + ' ' + str(ms) + ' ms':14s} " + " ".join(f"{c:>15s}" for c in cells))
        if name == "transient":
            cells = ["{:.3f} / {:.3f}".format(*np.sqrt(out[k] / m)) for k in KEYS]
            print(f"{'transient*':12s} {kind + ' ' + str(ms) + ' ms':14s} " + " ".join(f"{c:>15s}" for c in cells))

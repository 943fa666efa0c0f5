"""Every default controller on camera-quantized minutes, at three camera steps (the invariants of issue 18).

    python docs/measurements/safe_adaptation/quantized.py > docs/measurements/safe_adaptation/quantized.txt

The band-limited noise-free, the twin and the transient classes (tests/helpers/signal_classes.py,
6 s minutes), every sample of both minutes rounded to a step of 0.05, 0.25 and 1.0 x the training
minute's std per axis (signal_classes.quantize; the test class ``quantized`` is the band-limited
one at 0.05). The controllers as tests/control/test_invariants.py builds them. Per case: which
invariant fails (no residual sample beyond the raw peak-to-valley; the supervisor not worse than
the PID on RMS or P2V; no adaptive controller's P2V above the PID's), the RMS of some controllers
relative to the PID's (x, y) and the P2V of the linear predictive PID and its adaptive form, from
sample 2500 on.
"""

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path[:0] = [str(ROOT / "tests" / "helpers"), str(ROOT / "tests" / "control")]

import test_invariants as ti  # noqa: E402
from signal_classes import SignalClass, make, p2v, quantize, rms  # noqa: E402

from predictive_pointing.config import load_config  # noqa: E402

cfg = load_config(None)
cfg["control"]["mirror_readback"] = True
SHOWN = ("feedforward", "feedforward_adaptive", "linear_adaptive", "supervised", "lqg", "lqg_adaptive")
for base in ("bandlimited", "twin", "transient"):
    for step in (0.05, 0.25, 1.0):
        s0 = make(base, duration_s=6.0)
        s = SignalClass(f"{base} step {step}", quantize(s0.train, s0.train, step), quantize(s0.test, s0.train, step),
                        s0.ts, s0.onset)
        loop, ctrls = ti.build(cfg, s)
        done = {}
        for c in ctrls:
            done[c.name] = c.run(s.test, loop, done)
        raw = p2v(s.test[:, ti.VALID:])
        rp = done["traditional"].residual(s.test)[:, ti.VALID:]
        bad = []
        for name, res in done.items():
            r = res.residual(s.test)[:, ti.VALID:]
            far = np.abs(r - np.median(r, axis=1, keepdims=True)).max(axis=1)
            if np.any(far > raw):
                bad.append(f"{name} beyond the raw P2V {np.round(far / raw, 3).tolist()}")
            if name in ti.ADAPTIVE + ("supervised",) and np.any(p2v(r) > p2v(rp)):
                bad.append(f"{name} P2V / PID's {np.round(p2v(r) / p2v(rp), 3).tolist()}")
            if name == "supervised" and np.any(rms(r) > rms(rp)):
                bad.append(f"{name} RMS / PID's {np.round(rms(r) / rms(rp), 3).tolist()}")
        ratios = ", ".join(f"{n} {np.round(rms(done[n].residual(s.test)[:, ti.VALID:]) / rms(rp), 3).tolist()}"
                           for n in SHOWN)
        p2vs = ", ".join(f"{n} {np.round(p2v(done[n].residual(s.test)[:, ti.VALID:]) / p2v(rp), 3).tolist()}"
                         for n in ("linear", "linear_adaptive"))
        print(f"{s.name}: {'; '.join(bad) if bad else 'every invariant holds'}\n    RMS / PID's: {ratios}"
              f"\n    P2V / PID's: {p2vs}", flush=True)

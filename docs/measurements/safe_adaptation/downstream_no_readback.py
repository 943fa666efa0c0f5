"""The adaptive controllers downstream without a position readback, with and without the robust-stability vet.

    nice -n 10 python docs/measurements/safe_adaptation/downstream_no_readback.py > docs/measurements/safe_adaptation/downstream_no_readback.txt

Every signal class of tests/helpers/signal_classes.py (3 s, the controllers as tests/control/test_invariants.py
builds them with the default config), downstream (d_hat = y + G_model u everywhere), the true mirror 5 %
slower than the model (190 vs 200 Hz), the PID on the residual with gains (0.15, 0.08, 1e-4):

1. the pole radius of the loop through d_hat with the static feedforward FIR and with the adapted one of
   every 4th refit block (run upstream, no vet), at mirrors whose f is 2 / 5 / 10 % off (zeta the model's);
2. the relaxation's answer (control.relaxation.max_iter 100) for the static and the adaptive feedforward,
   the linear predictor and linear_adaptive: runs, RMS over the samples after the warm-up, the largest
   |residual - median| / the raw P2V, the refits vetoed; and the adaptive ones with the vet off
   (AdaptiveFeedforward.vets -> False, AdaptiveLinearForecaster.robust = None): as before it existed.
"""
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

root = Path(__file__).resolve().parents[3]
sys.path[:0] = [str(root / "tests" / "helpers"), str(root / "tests" / "control")]
import test_invariants as T  # noqa: E402
from signal_classes import CLASSES, make, p2v, rms  # noqa: E402

from predictive_pointing.control import PIDGains, mirror_tf  # noqa: E402
from predictive_pointing.control import adaptive as A  # noqa: E402
from predictive_pointing.control import downstream as ds  # noqa: E402

cfg = T.load_config(None)
cfg["control"]["mirror_readback"] = True  # (build() makes feedforward_identified; the loops below have none)
for cls in CLASSES:
    s = make(cls, duration_s=3.0)
    loop, ctrls = T.build(cfg, s)
    by = {c.name: c for c in ctrls}
    ff = by["feedforward_adaptive"]
    L = int(ff.fir.L)
    print(f"===== {cls} =====")
    for ax in range(2):
        h0 = ff.fir.h[ax]
        _, ad = ff._axis(s.test[ax], ff.fir.command(s.test)[ax], ax, loop)(None)
        cells = []
        for fa in (0.9, 0.95, 0.98, 1.02, 1.05, 1.1):
            poly = A.d_hat_loop(L, mirror_tf(200.0 * fa, 0.35, s.ts), loop.mirror)
            r0 = ds._max_radius(poly(h0))
            ra = [ds._max_radius(poly(h0 + th[1:, 0])) for th in ad.thetas[1::4]]
            cells.append(f"f x{fa}: static {r0:.4f} adapted {min(ra):.4f}-{max(ra):.4f}")
        taps = max(float(np.linalg.norm(th[1:, 0])) for th in ad.thetas[1:])
        print(f"  axis {'xy'[ax]}: adapted taps' largest norm {taps:.0f} (static {np.linalg.norm(h0):.0f}); pole radius: "
              + "; ".join(cells))
    lp = dataclasses.replace(loop, sensing="downstream", mirror_readback=False, mirror=mirror_tf(190.0, 0.35, s.ts),
                             mirror_model=loop.mirror, residual_gains=PIDGains(0.15, 0.08, 1e-4))
    raw = p2v(s.test[:, T.VALID:])
    for vetted in (True, False):
        for name in ("feedforward", "feedforward_adaptive", "linear", "linear_adaptive"):
            if not vetted and not name.endswith("_adaptive"):
                continue
            c = by[name]
            if name == "feedforward_adaptive" and not vetted:
                c.vets = lambda loop: False
            if name == "linear_adaptive":
                c._forecast.robust = (200.0, 0.35, 10.0) if vetted else None
            t0 = time.process_time()
            try:
                r = ds.relax(ds.as_sensed(c, lp), s.test, None, lp, max_iter=100)
                res = r.residual(s.test)[:, T.VALID:]
                far = np.abs(res - np.median(res, axis=1, keepdims=True)).max(axis=1) / raw
                ev = r.events
                vet = "-" if ev is None or "vetoed" not in ev.columns else int(ev["vetoed"].dropna().sum())
                out = (f"runs {r.iterations:3d}, RMS {rms(res)[0]:.4f} / {rms(res)[1]:.4f}, far / raw P2V {far[0]:.3f} / "
                       f"{far[1]:.3f}, refits vetoed {vet}")
            except Exception as e:  # noqa: BLE001 (the point: what happened)
                out = f"{type(e).__name__}: {str(e)[:150]}"
            tag = "" if vetted else " (vet off)"
            print(f"  {name + tag:32s} {out}  [{time.process_time() - t0:.1f} s CPU]")

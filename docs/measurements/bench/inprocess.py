"""Per-sample compute of the bundles in one process (no socket): where a refit step lands.

    OPENBLAS_NUM_THREADS=1 python docs/measurements/bench/inprocess.py [SAMPLES] [CONTROLLER ...]

after ``measure.py`` (it reads ``results/quick/export_bench``). Times ``step + background`` of each
sample of the quick test minute (the first SAMPLES, default 60 s) and reports p50 / p99 / p99.9 / max,
separately for the samples that did refit work (a step of ``adaptive_streaming.BlockRefits``) and the others.
"""

import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.data import synthetic as syn
from predictive_pointing.deploy import runtime


def main(argv):
    n = int(argv[0]) if argv else 245902
    names = argv[1:] or ["traditional", "feedforward", "lqg", "feedforward_adaptive", "linear_adaptive", "supervised"]
    cfg = load_config("config/quick.yaml")
    params = dataclasses.replace(syn.SyntheticParams.from_config(cfg["data"]["synthetic"]), duration_s=60.0)
    xy = syn.generate_segment(params, 2).xy[:, :n]
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    print("| controller | all p50 / p99 / p99.9 / max, ms | refit-step samples: n, p50 / p99 / max, ms | other samples p99, ms |")
    print("|---|---|---|---|")
    for name in names:
        ctl = runtime.load_controller(Path("results/quick/export_bench") / name)
        ctl.reset()
        holder = getattr(ctl, "ff", None) or getattr(ctl, "forecaster", None)
        eng = getattr(holder, "engine", None)
        t = np.empty(n)
        work = np.zeros(n, dtype=bool)
        clock = time.perf_counter
        xs, ys = xy[0].tolist(), xy[1].tolist()
        for k in range(n):
            before = eng.steps if eng is not None else 0
            t0 = clock()
            ctl.step(xs[k], ys[k])
            ctl.background()
            t[k] = clock() - t0
            if eng is not None:
                work[k] = eng.steps > before
        q = lambda a, p: 1e3 * float(np.percentile(a, p)) if a.size else float("nan")
        w, o = t[work], t[~work]
        print(f"| {name} | {q(t, 50):.3f} / {q(t, 99):.3f} / {q(t, 99.9):.3f} / {1e3 * t.max():.3f} | "
              f"{w.size}, {q(w, 50):.3f} / {q(w, 99):.3f} / {1e3 * w.max() if w.size else float('nan'):.3f} | "
              f"{q(o, 99):.3f} |", flush=True)
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main(sys.argv[1:])

"""Side by side in one process: the streaming scheduler before (each job paced on its own)
and after (earliest deadline first at an even rate), same model and signal, one thread.

python docs/measurements/streaming_schedule/old_vs_new.py OLD_STREAMING_PY [steps] [rounds]
OLD_STREAMING_PY: `git show d6c34b4:src/predictive_pointing/model/streaming.py` with its two
relative imports made absolute. Rounds alternate old/new; also each with the cyclic GC off.
"""
import gc
import importlib.util
import sys

import numpy as np
import torch

from predictive_pointing.model import streaming as new
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP

spec = importlib.util.spec_from_file_location("streaming_old", sys.argv[1])
old = importlib.util.module_from_spec(spec)
spec.loader.exec_module(old)
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 50000
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 2
torch.manual_seed(0)
torch.set_num_threads(1)
new.limit_blas_threads(1)
model = PatchMLP().eval()
n = model.cfg.window - 1 + steps
xy = np.cumsum(np.random.default_rng(3).normal(size=(2, n)), axis=1) * 0.01
scaler = MinMaxScaler.fit(xy)
TS_MS = 0.244
rows = []
for r in range(rounds):
    for name, mod in (("old", old), ("new", new)):
        for gc_off in (False, True):
            sp = mod.StreamingPredictor(model, scaler)
            if gc_off:
                gc.disable()
            res = new.timed_stream(sp, xy)
            gc.enable()
            lat = res["latency_s"][model.cfg.window - 1:] * 1e3
            comp = res["compute_s"][model.cfg.window - 1:] * 1e3
            rows.append((r, name, gc_off, np.percentile(lat, 99.9), np.percentile(comp, 99), np.percentile(comp, 99.9),
                         comp.mean(), np.mean(comp > TS_MS)))
print(f"# {steps} steps per run, paper-size model (random weights), one thread; ms; deadline Ts = {TS_MS} ms")
print("round sched gc_off  lat_p99.9  comp_p99  comp_p99.9  comp_mean  frac>Ts")
for r in rows:
    print(f"{r[0]:5d} {r[1]:5s} {str(r[2]):6s} {r[3]:10.4f} {r[4]:9.4f} {r[5]:11.4f} {r[6]:10.4f} {r[7]:8.4f}")
for name in ("old", "new"):
    for g in (False, True):
        sel = [x for x in rows if x[1] == name and x[2] == g]
        print(f"median {name} gc_off={g}: lat p99.9 {np.median([x[3] for x in sel]):.4f}  comp p99 "
              f"{np.median([x[4] for x in sel]):.4f}  frac>Ts {np.median([x[7] for x in sel]):.4f}")

"""The Patch-MLP's forecast with and without its dead units, one thread, side by side in one process.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python docs/measurements/fast_workflow/live_units.py RESULTS_DIR > live_units.txt

RESULTS_DIR is a finished default run (results/synthetic: models/patchmlp.pt, data/). For three test
minutes: the batch forecast (``FastBatchPredictor``, filter spectra included) pruned
(``fast_infer.live_units``) and unpruned (every unit live), CPU seconds (best of 2) and whether the
outputs are equal bit for bit; then the streaming predictor on the first 12,000 samples of one of
them, CPU per sample and the largest difference.
"""

import sys
import time

import numpy as np
import torch

from predictive_pointing.model import fast_infer
from predictive_pointing.model.checkpoint import load_checkpoint
from predictive_pointing.model.streaming import StreamingPredictor

torch.set_num_threads(1)
res = sys.argv[1]
model, scaler, _ = load_checkpoint(f"{res}/models/patchmlp.pt")
live = fast_infer.live_units


def every_unit(m):
    return [torch.arange(layer.out_features) for layer in m.mlp if isinstance(layer, torch.nn.Linear)][:-1]


def cpu(f, repeats=2):
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.process_time()
        out = f()
        best = min(best, time.process_time() - t)
    return best, out


print(f"model: {res}/models/patchmlp.pt, live units per hidden layer: {[len(u) for u in live(model)]} of "
      f"{[len(u) for u in every_unit(model)]}")
for seg in ("seg001", "seg027", "seg064"):
    d = np.load(f"{res}/data/segments/{seg}.npz")
    scaled = np.ascontiguousarray(scaler.transform(np.stack([d["x"], d["y"]])), dtype=np.float32)
    fast_infer.live_units = live
    t_p, out_p = cpu(lambda: fast_infer.FastBatchPredictor(model, max_length=scaled.shape[1])(scaled))
    fast_infer.live_units = every_unit
    t_f, out_f = cpu(lambda: fast_infer.FastBatchPredictor(model, max_length=scaled.shape[1])(scaled))
    fast_infer.live_units = live
    print(f"{seg}: batch forecast of {scaled.shape[1]} samples, CPU s pruned {t_p:.3f}, every unit {t_f:.3f} "
          f"({t_f / t_p:.0f}x); equal bit for bit: {np.array_equal(out_p, out_f)}")
xy = np.stack([d["x"], d["y"]])[:, :12000]
res_s = {}
for name, fn in (("pruned", live), ("every unit", every_unit)):
    fast_infer.live_units = fn
    sp = StreamingPredictor(model, scaler)
    t = time.process_time()
    res_s[name] = sp.predict_series(xy)
    res_s[name + " us"] = (time.process_time() - t) / xy.shape[1] * 1e6
fast_infer.live_units = live
ok = np.isfinite(res_s["every unit"])
print(f"seg064 streaming, 12000 samples: CPU per sample pruned {res_s['pruned us']:.1f} us, every unit "
      f"{res_s['every unit us']:.1f} us; largest difference {np.abs(res_s['pruned'] - res_s['every unit'])[ok].max():.2g} um")

"""Compare two sim_compare.py outputs: per segment and array, max |difference| (0: bit-identical), and the metric rows'
largest relative change of rms / p2v. python docs/measurements/adaptive/sim_diff.py A B seg001 ..."""
import sys
from pathlib import Path

import numpy as np
import pandas as pd

a, b = Path(sys.argv[1]), Path(sys.argv[2])
for s in sys.argv[3:]:
    za, zb = np.load(a / f"{s}.npz", allow_pickle=True), np.load(b / f"{s}.npz", allow_pickle=True)
    assert sorted(za.keys()) == sorted(zb.keys()), (s, sorted(za.keys()), sorted(zb.keys()))
    for k in za.keys():
        x, y = za[k], zb[k]
        if x.dtype.kind in "fc":
            d = np.abs(x - y)
            diff = np.nanmax(d) if d.size else 0.0
            nan_same = np.array_equal(np.isnan(x), np.isnan(y))
            where = np.nonzero(np.nan_to_num(d).max(axis=0) > 0)[0] if d.ndim == 2 and diff > 0 else []
            print(f"{s} {k:45s} max|diff| {diff:.3e} nan-same {nan_same}"
                  + (f" differing samples {where.min()}..{where.max()} of {x.shape[-1]}" if len(where) else ""))
        else:
            print(f"{s} {k:45s} equal {np.array_equal(x, y)}")
    ca, cb = pd.read_csv(a / f"{s}.csv"), pd.read_csv(b / f"{s}.csv")
    for col in ("rms", "p2v"):
        rel = np.abs(cb[col] - ca[col]) / np.abs(ca[col])
        i = int(rel.idxmax())
        print(f"{s} rows {col}: max relative change {rel.max():.3e} ({ca.controller[i]} {ca.axis[i]}); rows changed "
              f"{int((rel > 0).sum())} of {len(rel)}")

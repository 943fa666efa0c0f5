"""The issue's done-when checks on docs/measurements/faults/faults.csv (made by run_study.py).

python docs/measurements/faults/checks.py > docs/measurements/faults/checks.txt
"""
from pathlib import Path

import numpy as np
import pandas as pd

t = pd.read_csv(Path(__file__).parent / "faults.csv")
num = t.select_dtypes("number").to_numpy()
print(f"rows {len(t)}; all numbers finite: {bool(np.all(np.isfinite(num)))}; every residual within its bound: "
      f"{bool(t['bounded'].all())}; largest |residual| / bound: {float((t['max_abs_residual'] / t['bound']).max()):.3f}")
key = ["segment_id", "fault", "axis"]
pid = t[t["controller"] == "traditional"].set_index(key)
sup = t[t["controller"] == "supervised"].set_index(key)
if len(sup):
    j = pd.merge(sup, pid, left_index=True, right_index=True, suffixes=("", "_pid"))
    for col in ("rms_fault", "rms_after"):
        worse = j[j[col] > j[col + "_pid"] * (1 + 1e-9)]
        print(f"supervised worse than the PID in {col}: {len(worse)} of {len(j)} (segment, fault, axis)")
        for idx, r in worse.iterrows():
            print(f"   {idx}: {r[col]:.4f} vs PID {r[col + '_pid']:.4f} (+{100 * (r[col] / r[col + '_pid'] - 1):.1f} %)")
m = t.groupby(["fault", "controller"])[["rms_fault", "rms_after", "recovery_ms"]].mean()
print("\nblackout: RMS over the blackout / the 100 ms after, and the reduction vs the traditional PID (mean over segments and axes)")
b = m.loc["blackout"]
for c in b.index:
    print(f"   {c:26s} {b.loc[c, 'rms_fault']:.3f} ({100 * (1 - b.loc[c, 'rms_fault'] / b.loc['traditional', 'rms_fault']):+.1f} %)"
          f"  after {b.loc[c, 'rms_after']:.3f} ({100 * (1 - b.loc[c, 'rms_after'] / b.loc['traditional', 'rms_after']):+.1f} %)")
w = t[t["fault"] == "windup"].set_index(["segment_id", "axis", "controller"])["recovery_ms"].unstack()
print("\nwindup: recovery (ms) after the step's removal, per segment and axis")
print(w[["traditional", "traditional_no_antiwindup"]].round(1).to_string())
ratio = w["traditional_no_antiwindup"] / w["traditional"]
print(f"no anti-windup / anti-windup: min {ratio.min():.1f}x, mean {ratio.mean():.1f}x")
print("\nrecovery (ms, mean) per fault and controller")
print(m["recovery_ms"].unstack().round(1).to_string())

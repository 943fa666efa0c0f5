"""Tables of the downstream faults runs (run_downstream.py) side by side -> summary.txt.

    python docs/measurements/faults/downstream/summarise.py > docs/measurements/faults/downstream/summary.txt
"""
from pathlib import Path

import numpy as np
import pandas as pd

here = Path(__file__).parent
runs = [d.name for d in sorted(here.iterdir()) if (d / "faults.csv").exists()]
pd.set_option("display.width", 250)
pd.set_option("display.max_columns", 40)
pd.set_option("display.max_rows", 400)
tabs = {r: pd.read_csv(here / r / "faults.csv") for r in runs}
print("runs:", ", ".join(runs))
failed = [d.name for d in sorted(here.iterdir()) if d.is_dir() and (d / "run.log").exists() and not (d / "faults.csv").exists()]
for r in failed:  # a run that stopped (its run.log says why)
    print(f"no table: {r}: " + next((ln.split(": ", 1)[1] for ln in (here / r / "run.log").read_text().splitlines()
                                      if "LoopDivergence: " in ln and not ln.startswith("#")), "see its run.log")[:300])
for r, t in tabs.items():
    num = t[["rms_fault", "rms_after", "peak_command", "max_abs_residual"]].to_numpy()
    key = ["segment_id", "fault", "axis"]
    p = t[t.controller == "traditional"].set_index(key)
    s = t[t.controller == "supervised"].set_index(key)
    worse = {c: float(((s[c] / p[c] - 1) * 100).max()) if len(s) else float("nan")
             for c in ("rms_fault", "rms_after", "p2v_fault", "p2v_after")}
    w = t[t.fault == "windup"].set_index(["controller", "axis"])["recovery_ms"]
    aw, no = w["traditional"], w["traditional_no_antiwindup"]
    print(f"\n{r}: {len(t)} rows, finite {bool(np.isfinite(num).all())}, all bounded {bool(t['bounded'].all())}, "
          f"max |r| / bound {float((t['max_abs_residual'] / t['bound']).max()):.3f}")
    print("  supervised vs traditional, largest excess %: " + ", ".join(f"{k} {v:+.3f}" for k, v in worse.items()))
    print(f"  windup recovery (ms, x / y): anti-windup {aw['x']:.1f} / {aw['y']:.1f}, without {no['x']:.1f} / {no['y']:.1f}"
          f" ({min(no / aw):.1f}x faster at the least)")
cols = ["traditional", "patchmlp", "feedforward", "feedforward_adaptive", "supervised"]
for metric in ("rms_fault", "rms_after", "recovery_ms"):
    print(f"\n{metric}, mean of the axes (run / fault x controller):")
    rows = []
    for r, t in tabs.items():
        g = t.groupby(["fault", "controller"])[metric].mean().unstack()
        g = g[[c for c in cols if c in g.columns]]
        g.insert(0, "run", r)
        rows.append(g.reset_index())
    print(pd.concat(rows).set_index(["fault", "run"]).sort_index().round(3).to_string())

"""The issue's done-when checks on the faults tables made by run_study.py, per twin variant.

python docs/measurements/faults/checks.py > docs/measurements/faults/checks.txt
"""
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).parent
KEY = ["segment_id", "fault", "axis"]
DAC_TOL = 1e-4  # relative: the transfer's corrected commands are rounded to the 16-bit DAC grid


def supervisor_vs_pid(t):
    pid = t[t["controller"] == "traditional"].set_index(KEY)
    sup = t[t["controller"] == "supervised"].set_index(KEY)
    j = pd.merge(sup, pid, left_index=True, right_index=True, suffixes=("", "_pid"))
    print("supervised vs the traditional PID, per (segment, fault, axis): (supervised / PID - 1) in %")
    for col in ("rms_fault", "rms_after", "p2v_fault", "p2v_after"):
        rel = j[col] / j[col + "_pid"].where(j[col + "_pid"] > 0) - 1  # a one-frame window has no P2V
        rel = rel.dropna()
        worst = rel.idxmax()
        print(f"   {col:9s}: worst {100 * rel.max():+.4f} % at {worst}; worse in {int((rel > 1e-9).sum())} of {len(rel)} "
              f"cells, by more than {100 * DAC_TOL:g} % in {int((rel > DAC_TOL).sum())}; median {100 * rel.median():+.2f} %")
        for idx, v in rel[rel > DAC_TOL].items():
            print(f"      {idx}: {j.loc[idx, col]:.4f} vs PID {j.loc[idx, col + '_pid']:.4f} ({100 * v:+.3f} %)")
    return j


def report(variant):
    path = HERE / variant / "faults.csv"
    t = pd.read_csv(path)
    print(f"===== {variant} ({path.relative_to(HERE.parent.parent.parent)}) =====")
    num = t.select_dtypes("number").to_numpy()
    print(f"rows {len(t)}; all numbers finite: {bool(np.all(np.isfinite(num)))}; every residual within its bound: "
          f"{bool(t['bounded'].all())}; largest |residual| / bound: {float((t['max_abs_residual'] / t['bound']).max()):.3f}")
    supervisor_vs_pid(t)
    m = t.groupby(["fault", "controller"])[["rms_fault", "rms_after", "rms_fault_clean", "rms_after_clean",
                                             "recovery_ms"]].mean()
    print("\nblackout (30 ms): RMS over the blackout / the 100 ms after, the reduction vs the traditional PID, and the same "
          "windows without the fault (mean over segments and axes)")
    b = m.loc["blackout"]
    for c in b.index:
        print(f"   {c:26s} {b.loc[c, 'rms_fault']:.3f} ({100 * (1 - b.loc[c, 'rms_fault'] / b.loc['traditional', 'rms_fault']):+.1f} %,"
              f" fault-free {b.loc[c, 'rms_fault_clean']:.3f})"
              f"  after {b.loc[c, 'rms_after']:.3f} ({100 * (1 - b.loc[c, 'rms_after'] / b.loc['traditional', 'rms_after']):+.1f} %,"
              f" fault-free {b.loc[c, 'rms_after_clean']:.3f})")
    w = t[t["fault"] == "windup"].set_index(["segment_id", "axis", "controller"])["recovery_ms"].unstack()
    print("\nwindup: recovery (ms) after the step's removal, per segment and axis")
    print(w[["traditional", "traditional_no_antiwindup"]].round(1).to_string())
    ratio = w["traditional_no_antiwindup"] / w["traditional"]
    print(f"no anti-windup / anti-windup: min {ratio.min():.1f}x, mean {ratio.mean():.1f}x")
    print("\nrecovery (ms, mean over segments and axes; 'recovered' share in brackets where < 1) per fault and controller")
    rec = t.groupby(["fault", "controller"]).agg(ms=("recovery_ms", "mean"), ok=("recovered", "mean"))
    cells = rec.apply(lambda r: f"{r['ms']:.1f}" + ("" if r["ok"] == 1 else f" [{r['ok']:.2f}]"), axis=1).unstack()
    print(cells.fillna("").to_string())
    print()


for v in ("quick", "bandlimited"):
    if (HERE / v / "faults.csv").exists():
        report(v)

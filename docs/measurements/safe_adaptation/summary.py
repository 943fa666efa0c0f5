"""Before-vs-after table of measure.py's CSVs. Usage: python summary.py before.csv after.csv > summary.md

Per signal class and controller: mean RMS reduction vs the traditional PID (per minute, then the
mean over minutes; x / y), the worst P2V gain (residual P2V / raw P2V) over minutes and axes, the
worst residual sample's distance from the residual's median in units of the raw P2V, and on
line_onset the worst recovery time after the onset (ms).
"""
import sys

import numpy as np
import pandas as pd

frames = {Path: pd.read_csv(Path) for Path in sys.argv[1:]}
order = ["traditional", "linear", "feedforward", "feedforward_adaptive", "linear_adaptive",
         "feedforward_identified", "supervised"]


def table(df):
    out = {}
    for (cls, ctrl), g in df.groupby(["cls", "controller"]):
        pid = df[(df.cls == cls) & (df.controller == "traditional")].set_index("segment")
        g = g.set_index("segment")
        red = [float(np.mean((pid.loc[g.index, f"rms_gain_{a}"] - g[f"rms_gain_{a}"]) / pid.loc[g.index, f"rms_gain_{a}"]) * 100)
               for a in "xy"]
        p2v = float(g[["p2v_gain_x", "p2v_gain_y"]].to_numpy().max())
        pid_p2v = float(pid[["p2v_gain_x", "p2v_gain_y"]].to_numpy().max())
        peak = float(g[["peak_over_p2v_x", "peak_over_p2v_y"]].to_numpy().max())
        rec = float(g["recovery_ms"].max()) if "recovery_ms" in g and g["recovery_ms"].notna().any() else np.nan
        out[(cls, ctrl)] = dict(red_x=red[0], red_y=red[1], p2v=p2v, pid_p2v=pid_p2v, peak=peak, rec=rec,
                                cpu=float(g["cpu_s"].mean()))
    return out


tabs = {k: table(v) for k, v in frames.items()}
labels = list(tabs)
print("| class | controller | " + " | ".join(f"RMS red. vs PID x / y ({l})" for l in labels) + " | "
      + " | ".join(f"worst P2V gain ({l})" for l in labels) + " | "
      + " | ".join(f"max residual / raw P2V ({l})" for l in labels) + " | "
      + " | ".join(f"recovery ms ({l})" for l in labels) + " | " + " | ".join(f"CPU s ({l})" for l in labels) + " |")
print("|" + "---|" * (2 + 5 * len(labels)))
for cls in ["twin", "bandlimited", "transient", "line_onset", "units"]:
    for ctrl in order:
        if (cls, ctrl) not in tabs[labels[0]]:
            continue
        cells = [tabs[l].get((cls, ctrl)) for l in labels]
        f = lambda fmt, key: " | ".join("" if c is None or not np.isfinite(c[key]) else fmt.format(c[key]) for c in cells)
        red = " | ".join("" if ctrl == "traditional" else f"{c['red_x']:.1f} / {c['red_y']:.1f}" for c in cells)
        print(f"| {cls} | {ctrl} | {red} | {f('{:.3f}', 'p2v')} | {f('{:.3f}', 'peak')} | {f('{:.0f}', 'rec')} | "
              f"{f('{:.2f}', 'cpu')} |")

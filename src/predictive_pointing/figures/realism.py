"""The robustness figure: each controller's RMS reduction vs the traditional PID in a real loop."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import style
from ._common import color, label


def plot_realism(table, stem: str | os.PathLike, synthetic: bool = False) -> list[Path]:
    """One panel per sensing x mirror error (one row of them per readback, where the table has
    several): reduction (mean of x and y) over the noise levels.

    ``table`` is ``tables/realism.csv`` (a DataFrame). Dashed lines: the reference condition
    (upstream, no noise, exact mirror). Crosses at 0: unstable or diverging loops.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    t = table.copy()
    t["noise"] = t["noise"].astype(str)
    ref = t[t["reference"].astype(bool)]
    t["readback"] = t["readback"].astype(str) if "readback" in t else "no"
    grid = t[~t["reference"].astype(bool)]
    panels = list(dict.fromkeys(zip(grid["sensing"], grid["mirror_error_pct"])))
    readbacks = list(dict.fromkeys(grid["readback"])) or ["no"]
    several = len(readbacks) > 1
    noises = list(dict.fromkeys(grid["noise"]))
    ctrls = [c for c in dict.fromkeys(grid["controller"]) if c != "traditional"]
    ncol = max(len(panels), 1)
    width = min(style.PAGE_W, 2.4 * ncol + 0.6)
    fig, axes = plt.subplots(len(readbacks), ncol, sharey=True, figsize=(width, 3.4 + 2.0 * (len(readbacks) - 1)),
                             squeeze=False)
    x = np.arange(len(noises))
    cells = [(ax, sp, rb, r) for r, rb in enumerate(readbacks) for ax, sp in zip(axes[r], panels)]
    for ax, (sensing, pct), rb, row in cells:
        sub = grid[(grid["sensing"] == sensing) & (grid["mirror_error_pct"] == pct) & (grid["readback"] == rb)]
        if sub.empty:  # upstream has no readback dimension
            ax.set_visible(False)
            continue
        for c in ctrls:
            cs = sub[sub["controller"] == c]
            y, bad = [], []
            for i, nz in enumerate(noises):
                r = cs[cs["noise"] == nz]
                ok = r[r["status"] == "ok"]["reduction_pct"]
                y.append(float(ok.mean()) if len(ok) == len(r) and len(r) else np.nan)
                if len(r) and len(ok) < len(r):
                    bad.append(i)
            ax.plot(x, y, marker="o", ms=3, color=color(c), label=label(c))
            if bad:
                ax.plot(x[bad], np.zeros(len(bad)), ls="none", marker="x", ms=6, color=color(c))
            rr = ref[ref["controller"] == c]["reduction_pct"]
            if len(rr):
                ax.axhline(float(rr.mean()), color=color(c), lw=0.7, ls="--")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xticks(x, noises)
        if row == len(readbacks) - 1:
            ax.set_xlabel("sensor noise (fraction of raw RMS)")
        if row == 0:
            ax.set_title(f"{sensing}, mirror {pct:+g} %")
    for row, rb in enumerate(readbacks):
        axes[row][0].set_ylabel(f"readback {rb}\nreduction vs PID (%)" if several else "RMS reduction vs PID (%)")
    k = 3.4 / fig.get_figheight()  # margins in inches as for one row of panels
    handles, labels = axes[0][0].get_legend_handles_labels()
    ncol_legend = max(1, min(len(labels), 3 if width > 4 else 1))
    rows = -(-len(labels) // ncol_legend)
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.05 * k), ncol=ncol_legend, frameon=False,
               fontsize=7)
    # title and its key inside the canvas at any width (one panel: 3 inches); legend rows below the axes
    fig.suptitle("How much survives a real loop", fontsize=9, y=1 - 0.015 * k)
    key = ("; " if width > 4 else "\n").join(["dashed: upstream, no noise, exact mirror",
                                               "x at 0: unstable or not converging"])
    fig.text(0.5, 1 - 0.08 * k, key, ha="center", va="top", fontsize=7)
    fig.subplots_adjust(top=1 - k * (0.22 if width > 4 else 0.28), bottom=k * (0.24 + 0.055 * rows),
                        left=(0.8 if several else 0.6) / width + 0.04, right=0.97, wspace=0.08, hspace=0.25)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

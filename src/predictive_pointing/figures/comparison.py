"""All controllers compared: reduction of RMS/P2V/FWHM vs the traditional PID, x and y."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from . import style
from ._common import AXES, color, label

#: the paper's table (Patch-MLP vs traditional PID), per cent
PAPER = {("x", "rms"): 17.2, ("x", "p2v"): 10.8, ("x", "fwhm"): 18.2,
         ("y", "rms"): 20.1, ("y", "p2v"): 12.5, ("y", "fwhm"): 21.4}
ORDER = ("persistence", "linear", "patchmlp", "oracle", "feedforward")
METRICS = ("rms", "p2v", "fwhm")


def plot_predictor_comparison(reductions: pd.DataFrame, stem: str | os.PathLike,
                              paper: dict | None = PAPER, synthetic: bool = False) -> list[Path]:
    """Grouped bars of ``reduction_pct`` ± ``sem_pct`` per controller, metric and axis.

    ``reductions`` has the columns of ``tables/reductions.csv``. The paper's Patch-MLP
    values are drawn as black diamonds when ``paper`` is given.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    red = reductions.copy()
    red["metric"] = red["metric"].str.lower()
    present = [p for p in ORDER if p in set(red["predictor"])]
    present += sorted(set(red["predictor"]) - set(present))
    fig, axs = plt.subplots(1, 3, figsize=(style.PAGE_W, 2.8), sharey=True)
    width = 0.8 / max(len(present), 1)
    for m, (ax, metric) in enumerate(zip(axs, METRICS)):
        for j, pred in enumerate(present):
            xs, ys, es = [], [], []
            for a, axis in enumerate(AXES):
                row = red[(red["predictor"] == pred) & (red["axis"] == axis) & (red["metric"] == metric)]
                if len(row):
                    xs.append(a - 0.4 + width * (j + 0.5))
                    ys.append(float(row["reduction_pct"].iloc[0]))
                    es.append(float(row["sem_pct"].iloc[0]) if "sem_pct" in row else 0.0)
            ax.bar(xs, ys, width * 0.9, yerr=es, capsize=1.5, color=color(pred),
                   label=label(pred) if m == 0 else None, error_kw={"lw": 0.7})
        if paper:
            jp = present.index("patchmlp") if "patchmlp" in present else len(present) // 2
            px = [a - 0.4 + width * (jp + 0.5) for a in range(2)]
            ax.scatter(px, [paper[(axis, metric)] for axis in AXES], marker="D", s=14, color="k",
                       zorder=5, label="paper (Patch-MLP)" if m == 0 else None)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(range(2), [f"{a.upper()}" for a in AXES])
        ax.set_title(metric.upper(), fontsize=8)
    axs[0].set_ylabel("reduction vs traditional PID (%)")
    fig.legend(loc="upper center", ncol=min(len(present) + 1, 4), bbox_to_anchor=(0.5, 0.995),
               framealpha=0.9)
    fig.subplots_adjust(bottom=0.2, top=0.74)  # legend above, the note below the panels: inside the figure
    fig.text(0.5, 0.01, "mean over test segments, error bars: standard error of the mean; "
             "positive = lower residual than the traditional PID", ha="center", va="bottom", fontsize=6)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

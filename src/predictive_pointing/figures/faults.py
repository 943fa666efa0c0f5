"""The faults figure: each controller's residual under each fault, and its recovery time."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import style
from ._common import color, label


def plot_faults(table, stem: str | os.PathLike, synthetic: bool = False) -> list[Path]:
    """Two panels per fault kind (means over segments and axes): RMS in the fault window and the
    following ``after_ms`` (bars; the fault-free RMS as a tick), and the time to recover.

    ``table`` is ``tables/faults.csv`` (a DataFrame).
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    faults = list(dict.fromkeys(table["fault"]))
    ctrls = list(dict.fromkeys(table["controller"]))
    g = table.groupby(["fault", "controller"], sort=False).mean(numeric_only=True)
    fig, axes = plt.subplots(2, 1, figsize=(style.PAGE_W, 4.6), sharex=True)
    x = np.arange(len(faults))
    w = 0.8 / max(len(ctrls), 1)
    for j, c in enumerate(ctrls):
        col = color(c) if c in style.COLORS else "white"  # a name without a colour: hatched
        hatch = None if c in style.COLORS else "////"
        xs = x - 0.4 + (j + 0.5) * w
        get = lambda col: np.array([g[col].get((f, c), np.nan) for f in faults], dtype=float)  # noqa: E731
        rms = np.sqrt((get("rms_fault") ** 2 + get("rms_after") ** 2) / 2)
        clean = np.sqrt((get("rms_fault_clean") ** 2 + get("rms_after_clean") ** 2) / 2)
        axes[0].bar(xs, rms, w, color=col, label=label(c), hatch=hatch, edgecolor="k" if hatch else None)
        axes[0].plot(xs, clean, ls="none", marker="_", ms=6, color="k")
        axes[1].bar(xs, get("recovery_ms"), w, color=col, hatch=hatch, edgecolor="k" if hatch else None)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("RMS, fault + after (log)")
    axes[1].set_ylabel("recovery (ms)")
    axes[1].set_xticks(x, faults)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(len(labels), 4), frameon=False)
    fig.suptitle("Sensor faults and a saturating mirror (ticks: the same controller without the fault)", y=1.0)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

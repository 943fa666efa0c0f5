"""Per-segment gains (RMS, P2V, FWHM; X and Y) over the ~10 h test, degraded points circled."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from . import style
from ._common import AXES, color, label

METRICS = ("rms", "p2v", "fwhm")


def plot_gains_over_time(segments: pd.DataFrame, stem: str | os.PathLike,
                         failures: pd.DataFrame | None = None,
                         controllers: tuple[str, str] = ("traditional", "patchmlp"),
                         synthetic: bool = False) -> list[Path]:
    """Gain G = metric(compensated)/metric(raw) per segment against hours, 3 × 2 panels.

    ``segments`` has the columns of ``tables/segments.csv`` (segment_id, hours, controller,
    axis, g_rms, g_p2v, g_fwhm). Points where the predictive controller (second of
    ``controllers``) is worse than the reference (first) are circled; segments that
    ``failures`` marks ``degraded`` (all three metrics) get a red band.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    ref, pred = controllers
    fig, axs = plt.subplots(3, 2, sharex=True, figsize=(style.PAGE_W, 5.2))
    failed_hours = []
    if failures is not None and len(failures) and "degraded" in failures:
        bad = failures.loc[failures["degraded"].astype(str).str.lower().isin(["true", "1"]), "segment_id"]
        hours_of = segments.drop_duplicates("segment_id").set_index("segment_id")["hours"]
        failed_hours = [float(hours_of[s]) for s in bad.astype(str) if s in hours_of.index]
    seg = segments.assign(segment_id=segments["segment_id"].astype(str))
    n_circled = 0
    for r, metric in enumerate(METRICS):
        col = f"g_{metric}"
        for c, axis in enumerate(AXES):
            ax = axs[r, c]
            sub = seg[seg["axis"] == axis]
            wide = sub.pivot_table(index=["segment_id", "hours"], columns="controller", values=col).reset_index()
            wide = wide.sort_values("hours")
            for h in failed_hours:
                ax.axvspan(h - 0.04, h + 0.04, color="#d62728", alpha=0.15, lw=0)
            for name in (ref, pred):
                if name in wide:
                    ax.plot(wide["hours"], wide[name], color=color(name), marker="o", ms=2,
                            lw=0.8, label=label(name))
            if ref in wide and pred in wide:
                worse = wide[wide[pred] > wide[ref]]
                n_circled += len(worse)
                ax.scatter(worse["hours"], worse[pred], s=40, facecolors="none",
                           edgecolors="#d62728", lw=0.9, zorder=5,
                           label="predictive worse" if r == 0 and c == 0 else None)
            ax.set_ylabel(f"G$_{{{metric.upper()}}}$ ({axis})")
            if r == 0:
                ax.set_title(f"{axis.upper()} axis", fontsize=8)
    for ax in axs[-1]:
        ax.set_xlabel("time since training segment (h)")
    handles, labels = axs[0, 0].get_legend_handles_labels()
    if failed_hours:
        from matplotlib.patches import Patch

        handles.append(Patch(color="#d62728", alpha=0.15))
        labels.append("failure (all three worse)")
    fig.subplots_adjust(top=0.86)  # title and legend above the panels, inside the figure
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 4), bbox_to_anchor=(0.5, 0.96),
               framealpha=0.9)
    fig.suptitle("Per-segment gains (smaller is better)", y=0.995, fontsize=9)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

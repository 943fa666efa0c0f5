"""Every controller's RMS gain per minute over the day, with the minimum-variance bound drawn under them."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from . import style
from ._common import AXES, color, label

#: drawn first (under the others), in this order; the rest follow in the table's order
ORDER = ("traditional", "linear", "patchmlp", "feedforward", "lqg")
#: not a causal controller: left out (it may sit under the bound)
NOT_SHOWN = ("oracle",)


def plot_bound(segments: pd.DataFrame, bound: pd.DataFrame | None, stem: str | os.PathLike,
               synthetic: bool = False) -> list[Path]:
    """RMS gain ``g_rms`` against hours per axis for every controller; the bound's gain as a shaded floor.

    ``segments``: columns of ``tables/segments.csv`` (segment_id, hours, controller, axis, g_rms);
    ``bound``: ``tables/bound.csv`` (segment_id, axis, bound_gain) or ``None`` / empty (no bound
    computed: the gains alone, said in the title). Log y axis: the bound is often 10x under the PID.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    seg = segments.assign(segment_id=segments["segment_id"].astype(str))
    names = [c for c in ORDER if c in set(seg["controller"])]
    names += [c for c in pd.unique(seg["controller"]) if c not in names and c not in NOT_SHOWN]
    hours = seg.drop_duplicates("segment_id").set_index("segment_id")["hours"]
    have_bound = bound is not None and len(bound) > 0
    fig, axs = plt.subplots(1, 2, sharey=True, figsize=(style.PAGE_W, 3.6))
    for ax, axis in zip(axs, AXES):
        sub = seg[seg["axis"] == axis]
        wide = sub.pivot_table(index="segment_id", columns="controller", values="g_rms")
        wide = wide.assign(hours=hours.reindex(wide.index).to_numpy()).sort_values("hours")
        if have_bound:
            b = bound.assign(segment_id=bound["segment_id"].astype(str))
            b = b[b["axis"] == axis].set_index("segment_id")["bound_gain"].reindex(wide.index)
            ax.fill_between(wide["hours"], 0, b.to_numpy(), color="#bbbbbb", alpha=0.6, lw=0, step="mid",
                            label="_bound area")
            ax.plot(wide["hours"], b.to_numpy(), color="#555555", lw=1.2, ls="--", drawstyle="steps-mid",
                    label="minimum-variance bound")
        for name in names:
            if name in wide:
                ax.plot(wide["hours"], wide[name], color=color(name), marker="o", ms=2, lw=0.7, label=label(name))
        ax.set_yscale("log")
        ax.set_title(f"{axis.upper()} axis", fontsize=8)
        ax.set_xlabel("time since training segment (h)")
    axs[0].set_ylabel("RMS gain (residual / raw)")
    handles, labels = axs[0].get_legend_handles_labels()
    ncol = min(len(labels), 4)
    rows = -(-len(labels) // ncol)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, bbox_to_anchor=(0.5, 0.01), frameon=False,
               fontsize=7)
    title = ("RMS gain per minute, the h-step bound under them (smaller is better)" if have_bound
             else "RMS gain per minute (no bound table: bound.enabled false)")
    fig.suptitle(title, y=0.98, fontsize=9)
    # title and legend inside the canvas: the legend's rows below the axes' labels
    fig.subplots_adjust(top=0.86, bottom=0.17 + 0.05 * rows, left=0.09, right=0.98, wspace=0.08)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

"""One-minute X and Y beam-centre trajectories: raw vs traditional PID vs predictive PID."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import style
from ._common import AXES, as_2d, color, envelope, label, unit_label


def plot_trajectories(ts: float, raw, residuals: dict, stem: str | os.PathLike,
                      controllers: tuple[str, ...] = ("traditional", "patchmlp"),
                      valid_from: int = 0, units: str = "px", title: str | None = None,
                      synthetic: bool = False, max_points: int = 6000) -> list[Path]:
    """Raw signal and the residuals of ``controllers`` against time, one panel per axis.

    ``raw`` and each ``residuals[c]`` are (2, n); samples before ``valid_from`` (warm-up,
    no forecast yet) are left out. The raw trace is centred on its mean so that all
    traces share one axis. Long traces are drawn as min/max envelopes.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    raw = as_2d(raw, "raw")[:, valid_from:]
    t = (np.arange(raw.shape[1]) + valid_from) * ts
    series = {"raw": raw - np.nanmean(raw, axis=1, keepdims=True)}
    for c in controllers:
        if c in residuals:
            series[c] = as_2d(residuals[c], c)[:, valid_from:]
    fig, axs = plt.subplots(2, 1, sharex=True, figsize=(style.PAGE_W, 3.8))
    for i, ax in enumerate(axs):
        for name, s in series.items():
            tt, xx = envelope(t, s[i], max_points)
            ax.plot(tt, xx, color=color(name), lw=0.6, label=label(name), alpha=0.9)
        ax.set_ylabel(f"{AXES[i]} − mean{unit_label(units)}")
        ax.text(0.005, 0.95, AXES[i].upper(), transform=ax.transAxes, fontweight="bold", va="top")
    axs[-1].set_xlabel("time (s)")
    axs[-1].set_xlim(t[0] if len(t) else 0, t[-1] if len(t) else 1)
    axs[0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=len(series), framealpha=0.9,
                  borderaxespad=0.2)
    fig.suptitle(title or "Beam-centre trajectories", y=0.99, fontsize=9)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

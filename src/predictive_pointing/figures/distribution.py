"""Beam-centre distribution (x, y scatter) with marginal densities per controller."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import style
from ._common import as_2d, color, label, unit_label


def plot_distribution(raw, residuals: dict, stem: str | os.PathLike,
                      controllers: tuple[str, ...] = ("traditional", "patchmlp"),
                      valid_from: int = 0, units: str = "px", max_points: int = 20000,
                      seed: int = 0, synthetic: bool = False) -> list[Path]:
    """2-D scatter of (x, y) about the mean with marginal KDEs: raw and each controller.

    Every series is centred on its own mean (the metrics are about the segment mean);
    the scatter draws a fixed random subsample of ``max_points`` points per series, the
    marginal densities use all samples (Gaussian KDE on a subsample of 20 000 at most).
    """
    style.apply_style()
    import matplotlib.pyplot as plt
    from scipy.stats import gaussian_kde

    series = {"raw": as_2d(raw, "raw")[:, valid_from:]}
    for c in controllers:
        if c in residuals:
            series[c] = as_2d(residuals[c], c)[:, valid_from:]
    rng = np.random.default_rng(seed)
    fig = plt.figure(figsize=(style.COLUMN_W * 1.25, style.COLUMN_W * 1.25))
    gs = fig.add_gridspec(2, 2, width_ratios=(4, 1.2), height_ratios=(1.2, 4), wspace=0.05, hspace=0.05)
    ax = fig.add_subplot(gs[1, 0])
    axx = fig.add_subplot(gs[0, 0], sharex=ax)
    axy = fig.add_subplot(gs[1, 1], sharey=ax)
    lim = 0.0
    centred = {}
    for name, s in series.items():
        ok = np.all(np.isfinite(s), axis=0)
        c = s[:, ok] - s[:, ok].mean(axis=1, keepdims=True)
        centred[name] = c
        if c.size:
            lim = max(lim, float(np.percentile(np.abs(c), 99.9)))
    lim = lim * 1.1 or 1.0
    grid = np.linspace(-lim, lim, 300)
    for name, c in centred.items():
        if c.shape[1] < 3:
            continue
        pick = rng.choice(c.shape[1], min(max_points, c.shape[1]), replace=False)
        ax.scatter(c[0, pick], c[1, pick], s=1.5, color=color(name), alpha=0.25, lw=0,
                   rasterized=True)
        kpick = pick[:20000]
        for i, (axm, vertical) in enumerate(((axx, False), (axy, True))):
            v = c[i, kpick]
            dens = gaussian_kde(v)(grid) if np.std(v) > 0 else np.zeros_like(grid)
            if vertical:
                axm.plot(dens, grid, color=color(name))
                axm.fill_betweenx(grid, dens, color=color(name), alpha=0.15)
            else:
                axm.plot(grid, dens, color=color(name), label=label(name))
                axm.fill_between(grid, dens, color=color(name), alpha=0.15)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel(f"x − mean{unit_label(units)}")
    ax.set_ylabel(f"y − mean{unit_label(units)}")
    axx.tick_params(labelbottom=False)
    axy.tick_params(labelleft=False)
    axx.set_ylabel("density")
    axy.set_xlabel("density")
    handles, labels = axx.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", bbox_to_anchor=(0.98, 0.98), fontsize=6,
               framealpha=0.9)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

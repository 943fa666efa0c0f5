"""One minute where a static controller fails: static vs adaptive filter and the supervisor's choice."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import style
from ._common import AXES, color, label, unit_label

#: controllers drawn when present, in this order
SHOWN = ("traditional", "feedforward", "feedforward_adaptive", "linear", "linear_adaptive", "supervised")


def sliding_rms(r: np.ndarray, n: int) -> np.ndarray:
    """RMS about the series mean over a trailing window of ``n`` samples, per row (2, len)."""
    r = np.asarray(r, dtype=float)
    c = r - r.mean(axis=-1, keepdims=True)
    cs = np.cumsum(np.concatenate([np.zeros(r.shape[:-1] + (1,)), c ** 2], axis=-1), axis=-1)
    out = np.full(r.shape, np.nan)
    out[..., n - 1:] = (cs[..., n:] - cs[..., :-n]) / n
    return np.sqrt(out)


def worst_minute(segments, static: str = "feedforward", baseline: str = "traditional") -> str | None:
    """The test segment where ``static``'s RMS gain exceeds ``baseline``'s most (either axis)."""
    wide = segments.pivot_table(index="segment_id", columns=["controller", "axis"], values="g_rms", aggfunc="first")
    if static not in wide.columns.get_level_values(0) or baseline not in wide.columns.get_level_values(0):
        return None
    ratio = np.maximum(wide[(static, "x")] / wide[(baseline, "x")], wide[(static, "y")] / wide[(baseline, "y")])
    return str(ratio.idxmax()) if ratio.notna().any() else None


def plot_adaptation(ts: float, raw, residuals: dict, stem: str | os.PathLike, active=None, switches=(),
                    valid_from: int = 0, window_s: float = 0.25, units: str = "", title: str | None = None,
                    synthetic: bool = False, max_points: int = 4000) -> list[Path]:
    """Sliding RMS of each controller's residual over the minute, per axis, and the supervisor's choice.

    ``residuals``: controller -> (2, n); ``active``: the supervisor's per-sample share of the
    learned controller (0 = PID, 1 = learned), ``(2, n)`` per axis or ``(n,)``, drawn in a bottom panel;
    ``switches``: sample indices of its switches (vertical ticks).
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    raw = np.asarray(raw, dtype=float)
    n = raw.shape[1]
    w = max(2, int(round(window_s / ts)))
    t = np.arange(n) * ts
    step = max(1, n // max_points)
    rows = 3 if active is not None else 2
    fig, axs = plt.subplots(rows, 1, sharex=True, figsize=(style.PAGE_W, 1.9 * rows + 0.4),
                            gridspec_kw={"height_ratios": [3, 3, 1.3][:rows]})
    for c in SHOWN:
        if c not in residuals:
            continue
        srms = sliding_rms(np.asarray(residuals[c], dtype=float)[:, valid_from:], w)
        tt = t[valid_from:]
        for i in range(2):
            axs[i].plot(tt[::step], srms[i, ::step], color=color(c), lw=0.9 if c != "supervised" else 1.2,
                        ls="--" if c == "supervised" else "-", label=label(c))
    for i in range(2):
        axs[i].set_ylabel(f"{AXES[i]} RMS, {window_s * 1e3:g} ms{unit_label(units)}")
        axs[i].set_yscale("log")
    axs[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=6, frameon=False)
    if active is not None:
        a = np.atleast_2d(np.asarray(active, dtype=float))  # (axes, n): the learned controller's share per axis
        for i, row in enumerate(a):
            axs[-1].plot(t[::step], row[::step], color=color("supervised"), lw=0.8, ls=("-", "--")[i % 2],
                         drawstyle="steps-post", label=f"{AXES[i]} axis" if len(a) > 1 else None)
        if len(a) > 1:
            axs[-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=6, frameon=False)
        axs[-1].set_ylim(-0.05, 1.05)
        axs[-1].set_yticks([0, 1], ["PID", "learned"])
        axs[-1].set_ylabel("supervisor")
        for k in switches:
            axs[-1].axvline(k * ts, color="k", lw=0.6)
    axs[-1].set_xlabel("time in the minute (s)")
    fig.subplots_adjust(right=0.75)  # room for the legends right of the panels, inside the figure
    fig.suptitle(title or "Residual RMS over the minute: static vs adaptive controllers", fontsize=9)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

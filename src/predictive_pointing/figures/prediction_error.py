"""Error of the predicted value vs the error caused by the 0.6 ms delay."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import schema_default
from . import style
from ._common import AXES, as_2d, color, unit_label


def delayed(d, ts: float, delay_s: float) -> np.ndarray:
    """``d(k*ts - delay)`` by linear interpolation (NaN before the first sample)."""
    d = as_2d(d, "signal")
    t = np.arange(d.shape[1]) * ts
    return np.vstack([np.interp(t - delay_s, t, row, left=np.nan) for row in d])


def plot_prediction_error(ts: float, truth, forecast, delayed_sig, stem: str | os.PathLike,
                          valid_from: int = 0, window_s: float = 0.1, units: str = "px",
                          delay_ms: float = schema_default("control.delay_ms"),
                          name: str = schema_default("metrics.paper_controller"),
                          synthetic: bool = False) -> list[Path]:
    """Forecast − truth against delayed − truth: a ``window_s`` excerpt and histograms.

    All three inputs are (2, n) on one time base (``forecast[:, k]`` estimates
    ``truth[:, k]``); samples before ``valid_from`` are left out. RMS in the legend.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    truth = as_2d(truth, "truth")[:, valid_from:]
    err_f = as_2d(forecast, "forecast")[:, valid_from:] - truth
    err_d = as_2d(delayed_sig, "delayed")[:, valid_from:] - truth
    n = truth.shape[1]
    t = (np.arange(n) + valid_from) * ts
    mid = n // 2
    w = max(2, min(n, int(round(window_s / ts))))
    sl = slice(max(0, mid - w // 2), max(0, mid - w // 2) + w)
    fig, axs = plt.subplots(2, 2, figsize=(style.PAGE_W, 4.2),
                            gridspec_kw={"width_ratios": (2.2, 1)})
    for i, axis in enumerate(AXES):
        ef, ed = err_f[i], err_d[i]
        rms_f = float(np.sqrt(np.nanmean(ef ** 2)))
        rms_d = float(np.sqrt(np.nanmean(ed ** 2)))
        lab_d = f"{delay_ms:g} ms delay (RMS {rms_d:.3g})"
        lab_f = f"prediction (RMS {rms_f:.3g})"
        ax = axs[i, 0]
        ax.plot(t[sl], ed[sl], color=color("traditional"), lw=0.7, label=lab_d)
        ax.plot(t[sl], ef[sl], color=color(name), lw=0.7, label=lab_f)
        ax.set_ylabel(f"{axis} error{unit_label(units)}")
        ax.legend(loc="upper right", fontsize=6, framealpha=0.9)
        ha = axs[i, 1]
        both = np.concatenate([ef[np.isfinite(ef)], ed[np.isfinite(ed)]])
        lim = float(np.percentile(np.abs(both), 99.5)) if both.size else 1.0
        bins = np.linspace(-lim, lim, 80)
        ha.hist(ed[np.isfinite(ed)], bins=bins, color=color("traditional"), histtype="step", lw=1.0, density=True)
        ha.hist(ef[np.isfinite(ef)], bins=bins, color=color(name), histtype="step", lw=1.0, density=True)
        ha.set_ylabel("density")
        ha.set_xlabel(f"{axis} error{unit_label(units)}")
    axs[1, 0].set_xlabel("time (s)")
    axs[0, 0].set_title(f"Error against the true position ({window_s:g} s excerpt)", fontsize=8)
    axs[0, 1].set_title("Error distribution (whole segment)", fontsize=8)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

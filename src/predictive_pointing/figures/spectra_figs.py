"""Spectral figures: PSD (linear / log y), raw PSD, Allan deviation, cumulative RMS."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import schema_default
from . import style
from ._common import AXES, color, label


def _two_panels(plt, sharey=False):
    """One panel per axis, side by side, page width."""
    fig, axs = plt.subplots(1, 2, figsize=(style.PAGE_W, 2.8), sharey=sharey)
    fig.subplots_adjust(top=0.84, bottom=0.2)
    return fig, axs


def _finish(fig, axs, ylabel, xlabel, title, synthetic, legend=True, legend_loc="upper right"):
    for i, ax in enumerate(axs):
        ax.set_title(f"{AXES[i].upper()} axis", fontsize=8)
        ax.set_xlabel(xlabel)
    axs[0].set_ylabel(ylabel)
    if legend:
        axs[1].legend(loc=legend_loc, framealpha=0.9)
    fig.suptitle(title, fontsize=9)
    style.mark_synthetic(fig, synthetic)


def plot_psd(f, psds: dict, stem: str | os.PathLike, log: bool = False,
             fmax: float = schema_default("diagnostics.fmax_hz"),
             units: str = "px", title: str | None = None, synthetic: bool = False) -> list[Path]:
    """Welch PSD of each series (``psds[name]`` is (2, len(f))), 0-``fmax`` Hz, per axis."""
    style.apply_style()
    import matplotlib.pyplot as plt

    f = np.asarray(f, dtype=float)
    keep = f <= fmax
    fig, axs = _two_panels(plt)
    for name, p in psds.items():
        p = np.asarray(p, dtype=float)
        for i, ax in enumerate(axs):
            ax.plot(f[keep], p[i][keep], color=color(name), lw=0.8, label=label(name))
    for ax in axs:
        ax.set_xlim(0, fmax)
        if log:
            ax.set_yscale("log")
        else:
            ax.set_ylim(bottom=0)
    _finish(fig, axs, f"PSD ({units}²/Hz)", "frequency (Hz)",
            title or f"Power spectral density ({'log' if log else 'linear'} scale)", synthetic,
            legend=len(psds) > 1)
    return style.save(fig, stem)


def plot_allan(taus, adevs: dict, stem: str | os.PathLike, units: str = "px",
               synthetic: bool = False) -> list[Path]:
    """Overlapping Allan deviation against averaging time, log-log, per axis.

    ``taus`` is shared (1-D) or given per series as ``adevs[name] = (taus, (2, m))``.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    fig, axs = _two_panels(plt, sharey=True)
    for name, val in adevs.items():
        tau, a = val if isinstance(val, tuple) else (taus, val)
        tau = np.asarray(tau, dtype=float)
        a = np.asarray(a, dtype=float)
        for i, ax in enumerate(axs):
            row = a[i] if a.ndim == 2 else a
            tt = tau[i] if tau.ndim == 2 else tau
            ax.loglog(tt, row, color=color(name), marker=".", ms=2, lw=0.9, label=label(name))
    _finish(fig, axs, f"Allan deviation ({units})", "averaging time τ (s)",
            "Allan deviation", synthetic)
    return style.save(fig, stem)


def plot_cumulative_rms(f, crms: dict, stem: str | os.PathLike,
                        fmax: float = schema_default("diagnostics.fmax_hz"),
                        units: str = "px", synthetic: bool = False) -> list[Path]:
    """Cumulative RMS of the residual over frequency (``crms[name]`` is (2, len(f)))."""
    style.apply_style()
    import matplotlib.pyplot as plt

    f = np.asarray(f, dtype=float)
    keep = f <= fmax
    fig, axs = _two_panels(plt)
    for name, c in crms.items():
        c = np.asarray(c, dtype=float)
        for i, ax in enumerate(axs):
            ax.plot(f[keep], c[i][keep], color=color(name), lw=1.0, label=label(name))
            ax.annotate(f"{c[i][keep][-1]:.3g}", (f[keep][-1], c[i][keep][-1]), xytext=(-2, 2),
                        textcoords="offset points", ha="right", va="bottom", fontsize=6,
                        color=color(name))
    top = max(float(np.nanmax(np.asarray(c, dtype=float)[:, keep])) for c in crms.values()) if crms else 1.0
    for ax in axs:
        ax.set_xlim(0, fmax)
        ax.set_ylim(0, 1.12 * top)  # room for the end-value labels
    _finish(fig, axs, f"cumulative RMS ({units})", "frequency (Hz)",
            "Cumulative RMS of the residual jitter", synthetic, legend_loc="lower right")
    return style.save(fig, stem)


def compute_psds(series: dict, ts: float, nperseg: int = schema_default("diagnostics.nperseg"),
                 fmax: float = schema_default("diagnostics.fmax_hz")):
    """Welch PSD of each (2, n) series via :mod:`predictive_pointing.spectra`; NaNs dropped.

    Returns ``f`` and ``{name: (2, len(f))}``.
    """
    from .. import spectra

    out = {}
    f = None
    for name, s in series.items():
        rows = []
        for row in np.asarray(s, dtype=float):
            row = row[np.isfinite(row)]
            fi, p = spectra.welch_psd(row, ts, nperseg=min(nperseg, len(row)), fmax=fmax)
            f = np.asarray(fi)
            rows.append(np.asarray(p))
        out[name] = np.vstack(rows)
    return f, out


def compute_allan(series: dict, ts: float):
    """Allan deviation of each (2, n) series: ``{name: (taus, (2, m))}``."""
    from .. import spectra

    out = {}
    for name, s in series.items():
        taus, rows = None, []
        for row in np.asarray(s, dtype=float):
            taus, a = spectra.allan_deviation(row[np.isfinite(row)], ts)
            rows.append(np.asarray(a))
        out[name] = (np.asarray(taus), np.vstack(rows))
    return out

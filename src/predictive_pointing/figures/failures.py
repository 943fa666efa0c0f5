"""Welch spectra of the degraded minutes against the training minute, the lines found marked."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import schema_default
from . import style
from ._common import AXES

#: at most this many degraded minutes are drawn one by one (the rest only count in the title)
MAX_DEGRADED_SHOWN = 6


def failure_spectra(train_xy, degraded: dict, good: dict, ts: float,
                    nperseg: int = schema_default("diagnostics.nperseg"),
                    fmax: float = schema_default("diagnostics.fmax_hz")) -> dict:
    """Welch PSDs (``spectra.welch_psd``) of the training minute, the degraded and the good minutes.

    Returns ``f``, ``train`` (2, F), ``degraded`` and ``good`` (id -> (2, F)); the figure's input
    (which may add ``n_degraded``, the number in all, and ``kind``, the word for the minutes shown).
    """
    from ..spectra import welch_psd

    f, train = welch_psd(train_xy, ts, nperseg=nperseg, fmax=fmax)
    spec = lambda xy: np.vstack([np.interp(f, *welch_psd(xy[i], ts, nperseg=nperseg, fmax=fmax)) for i in range(2)])
    return {"f": f, "train": train, "degraded": {k: spec(v) for k, v in degraded.items()},
            "good": {k: spec(v) for k, v in good.items()}}


def plot_failure_spectra(spectra: dict, stem: str | os.PathLike, lines_hz: tuple[float, ...] = (),
                         excess_db: float = schema_default("diagnostics.excess_db"),
                         fmax: float = schema_default("diagnostics.fmax_hz"), units: str = "px",
                         synthetic: bool = False) -> list[Path]:
    """Two rows per axis: the PSDs, and the excess over the training minute in dB.

    Top: the training minute (black), the good minutes as a grey band (their min to max), the
    degraded minutes (at most :data:`MAX_DEGRADED_SHOWN`, coloured). Bottom: ``10 log10(PSD /
    PSD_train)`` of the same, with the diagnostics' threshold ``excess_db`` dashed. Each line the
    diagnostics found (``lines_hz``) is marked on both rows and labelled with its frequency.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    f = np.asarray(spectra["f"], dtype=float)
    keep = (f > 0) & (f <= fmax)
    f = f[keep]
    train = np.asarray(spectra["train"], dtype=float)[:, keep]
    degraded = {k: np.asarray(v, dtype=float)[:, keep] for k, v in spectra["degraded"].items()}
    good = np.array([np.asarray(v, dtype=float)[:, keep] for v in spectra["good"].values()])
    shown = dict(list(degraded.items())[:MAX_DEGRADED_SHOWN])
    kind = str(spectra.get("kind", "degraded"))  # what the shown minutes are: degraded | novel-line | showcase
    colors = plt.get_cmap("autumn")(np.linspace(0.0, 0.75, max(len(shown), 1)))
    tiny = np.finfo(float).tiny
    db = lambda p, i: 10.0 * np.log10(np.maximum(p, tiny) / np.maximum(train[i], tiny))  # p: (..., F) of axis i

    fig, axs = plt.subplots(2, 2, figsize=(style.PAGE_W, 4.4), sharex=True, sharey="row",
                            gridspec_kw={"height_ratios": [3, 2]})
    fig.subplots_adjust(left=0.09, right=0.98, top=0.80, bottom=0.11, hspace=0.08, wspace=0.06)
    for i in range(2):
        top, bottom = axs[0, i], axs[1, i]
        if len(good):
            top.fill_between(f, good[:, i].min(axis=0), good[:, i].max(axis=0), color="0.75", lw=0,
                             label=f"good minutes ({len(good)}, min-max)")
            gdb = db(good[:, i], i)
            bottom.fill_between(f, gdb.min(axis=0), gdb.max(axis=0), color="0.8", lw=0)
        top.plot(f, train[i], color="k", lw=0.9, label="training minute")
        for (sid, p), c in zip(shown.items(), colors):
            top.plot(f, p[i], color=c, lw=0.7, alpha=0.9, label=f"{kind} {sid}")
            bottom.plot(f, db(p[i], i), color=c, lw=0.7, alpha=0.9)
        bottom.axhline(0.0, color="k", lw=0.6)
        bottom.axhline(excess_db, color="#555555", ls="--", lw=0.7)
        for hz in lines_hz:
            for ax in (top, bottom):
                ax.axvline(hz, color="#1f77b4", ls=":", lw=1.0)
            top.annotate(f"{hz:.1f} Hz", (hz, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                         textcoords="offset points", ha="left", va="top", fontsize=7, color="#1f77b4")
        top.set_yscale("log")
        top.set_title(f"{AXES[i].upper()} axis", fontsize=8)
        bottom.set_xlim(0, fmax)
        bottom.set_xlabel("frequency (Hz)")
    axs[1, 0].annotate(f"diagnostics' threshold {excess_db:g} dB", (0.99, excess_db), xycoords=("axes fraction", "data"),
                       xytext=(0, 2), textcoords="offset points", ha="right", va="bottom", fontsize=6, color="#555555")
    axs[0, 0].set_ylabel(f"Welch PSD ({units}²/Hz)")
    axs[1, 0].set_ylabel("excess over\ntraining (dB)")
    handles, labels = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.925), ncol=min(len(labels), 4),
               fontsize=6, frameon=False)
    n = int(spectra.get("n_degraded", len(degraded)))  # degraded minutes in all (more may exist than were passed)
    more = f", {len(shown)} shown" if n > len(shown) else ""
    fig.suptitle(f"{kind.capitalize()} minutes ({n}{more}) vs the training minute", fontsize=9, y=0.985)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

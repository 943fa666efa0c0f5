"""Spectra of failure segments against the training segment, the novel line marked."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import schema_default
from . import style
from ._common import AXES


def plot_failure_spectra(f, train, segments: dict, stem: str | os.PathLike,
                         peaks_hz: tuple[float, ...] = (67.7,),
                         fmax: float = schema_default("diagnostics.fmax_hz"),
                         ylabel: str = "FFT amplitude (px)", log: bool = True,
                         synthetic: bool = False) -> list[Path]:
    """Spectrum of the training segment (black) and of each failure segment, per axis.

    ``train`` is (2, len(f)); ``segments[segment_id]`` likewise (FFT amplitude or PSD,
    named by ``ylabel``). Each frequency of ``peaks_hz`` is marked by a dashed line.
    """
    style.apply_style()
    import matplotlib.pyplot as plt

    f = np.asarray(f, dtype=float)
    keep = (f <= fmax) & (f > 0)
    fig, axs = plt.subplots(1, 2, figsize=(style.PAGE_W, 2.8), sharey=True)
    fig.subplots_adjust(top=0.84, bottom=0.2)
    cmap = plt.get_cmap("autumn")
    train = np.asarray(train, dtype=float)
    for i, ax in enumerate(axs):
        for j, (sid, s) in enumerate(segments.items()):
            s = np.asarray(s, dtype=float)
            ax.plot(f[keep], s[i][keep], lw=0.6, alpha=0.8,
                    color=cmap(j / max(len(segments) - 1, 1) * 0.8), label=f"segment {sid}")
        ax.plot(f[keep], train[i][keep], color="k", lw=0.8, label="training segment")
        for p in peaks_hz:
            ax.axvline(p, color="#d62728", ls="--", lw=0.8)
            ax.annotate(f"{p:.1f} Hz", (p, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -3), textcoords="offset points", ha="left", va="top",
                        fontsize=7, color="#d62728")
        if log:
            ax.set_yscale("log")
        ax.set_xlim(0, fmax)
        ax.set_xlabel("frequency (Hz)")
        ax.set_title(f"{AXES[i].upper()} axis", fontsize=8)
    axs[0].set_ylabel(ylabel)
    handles, labels = axs[0].get_legend_handles_labels()
    if len(handles) > 8:  # keep the legend legible: training + first failure segments
        handles, labels = handles[-1:] + handles[:6], labels[-1:] + labels[:6]
        labels[-1] += f" (+{len(segments) - 6} more)"
    axs[1].legend(handles, labels, loc="upper right", fontsize=6, framealpha=0.9)
    fig.suptitle("Spectra of failure segments vs training data", fontsize=9)
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, stem)

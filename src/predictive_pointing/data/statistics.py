"""Data summary of a prepared dataset: per-segment sampling and raw jitter, training PSD.

Written by the prepare stage as ``data/summary.csv`` and ``data/summary_psd.{png,pdf}``,
so a user sees what went in (duration, Ts, RMS, P2V per segment) before any model runs.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd
from scipy import signal

from ..io import write_csv
from .segments import Segment, read_index, read_segment

#: columns of ``summary.csv``, in order
SUMMARY_COLUMNS = [
    "segment_id", "start_time", "role", "n_samples", "ts_s", "duration_s",
    "rms_x", "rms_y", "p2v_x", "p2v_y", "filled_frames",
]

#: Welch settings of the PSD figure (the diagnostics' resolution: 0.5 Hz at 0.244 ms)
NPERSEG = 8192
FMAX_HZ = 300.0


def summary_row(seg: Segment) -> dict:
    """One row: sampling and raw RMS (about the mean) and P2V (max - min) per axis."""
    xy = np.asarray(seg.xy, dtype=np.float64)
    rms = np.std(xy, axis=1)
    p2v = np.ptp(xy, axis=1)
    return {
        "segment_id": seg.segment_id,
        "start_time": seg.start_time,
        "role": seg.role,
        "n_samples": seg.n_samples,
        "ts_s": seg.ts,
        "duration_s": seg.duration_s,
        "rms_x": float(rms[0]),
        "rms_y": float(rms[1]),
        "p2v_x": float(p2v[0]),
        "p2v_y": float(p2v[1]),
        "filled_frames": 0 if seg.filled is None else int(np.sum(seg.filled)),  # data.gaps: inserted for dropped frames
    }


def summarize(segments: Iterable[Segment]) -> pd.DataFrame:
    """Summary table of ``segments`` (consumed one at a time), columns :data:`SUMMARY_COLUMNS`."""
    return pd.DataFrame([summary_row(s) for s in segments], columns=SUMMARY_COLUMNS)


def training_psd(segment: Segment, nperseg: int = NPERSEG) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD of both axes (Hann window, 50 % overlap, mean removed): ``f``, ``P`` (2, nf)."""
    nper = min(nperseg, segment.n_samples)
    return signal.welch(segment.xy, fs=1.0 / segment.ts, nperseg=nper, axis=-1)


def plot_training_psd(segment: Segment, path_stem: str | os.PathLike, synthetic: bool) -> list[Path]:
    """Plot the training segment's PSD (x and y, 0-300 Hz, log scale); write PNG + PDF."""
    from ..figures import style

    import matplotlib.pyplot as plt

    style.apply_style()
    f, psd = training_psd(segment)
    keep = (f > 0) & (f <= FMAX_HZ)
    units = segment.units or "a.u."
    fig, ax = plt.subplots(figsize=(style.COLUMN_W * 1.6, 2.6))
    for row, (axis, colour) in enumerate((("x", "#1f77b4"), ("y", "#d62728"))):
        ax.semilogy(f[keep], psd[row, keep], color=colour, label=f"{axis} axis")
    ax.set_xlim(0, FMAX_HZ)
    ax.set_xlabel("Frequency (Hz)")
    ax.set_ylabel(f"PSD ({units}$^2$/Hz)")
    df = f[1] - f[0] if len(f) > 1 else float("nan")
    ax.set_title(f"Training segment {segment.segment_id}: Welch PSD ({df:.2f} Hz resolution)")
    ax.legend(loc="upper right")
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, path_stem)


def write_summary(
    index_csv: str | os.PathLike, out_csv: str | os.PathLike, out_png_stem: str | os.PathLike
) -> list[Path]:
    """Summarise the prepared dataset of ``index_csv``: write the CSV and the training PSD.

    Returns the written paths (CSV, PNG, PDF). Segments are read one at a time.
    """
    index = read_index(index_csv)
    rows, train = [], None
    for _, row in index.iterrows():
        seg = read_segment(row["path"], row)
        rows.append(summary_row(seg))
        if seg.role == "train":
            train = seg
    frame = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    write_csv(out_csv, frame)
    synthetic = bool((index["source"].astype(str) == "synthetic").any())
    figures = plot_training_psd(train, out_png_stem, synthetic=synthetic)
    return [Path(out_csv), *figures]

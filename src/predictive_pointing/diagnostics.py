"""Failure diagnostics: which test segments the predictive controller degrades, and why.

The paper: a few minutes show all three metrics worse than the traditional PID at once,
and each carries a 67.7 Hz line that the training minute lacks. Here
:func:`degraded_flags` marks such segments from the gains, :func:`novel_peaks` lists a
segment's spectral peaks that exceed the training spectrum, :func:`failures_table` joins
both per test segment and :func:`line_association` counts how a line and the failures
go together.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .config import schema_default
from .errors import DataError
from .metrics import AXES, METRICS

#: novel peaks: the training PSD is taken as its maximum within this many bins either side (a line
#: that merely shifts by a bin is not novel), and peaks of both axes this close merge (no config key)
MERGE_BINS = 2

FAILURE_COLUMNS = [
    "segment_id", "start_time", "hours", "degraded_rms", "degraded_p2v", "degraded_fwhm",
    "degraded", "novel_peaks_hz", "novel_excess_db",
]


def degraded_flags(
    segments_df: pd.DataFrame, predictor: str = schema_default("metrics.paper_controller"),
    baseline: str = "traditional",
) -> pd.DataFrame:
    """Per segment: where ``predictor``'s gain is higher (worse) than ``baseline``'s.

    Columns ``degraded_<metric>_<axis>`` per axis; ``degraded_<axis>`` when all three
    metrics are worse on that axis; combined over axes ``degraded_<metric>`` when the
    metric is worse on *either* axis (one axis failing is a failure of the beam), and
    ``degraded`` (a failure) when all three combined flags hold at once.
    Rows follow the segments' order in ``segments_df``.
    """
    need = ["segment_id", "controller", "axis"] + [f"g_{m}" for m in METRICS]
    missing = [c for c in need if c not in segments_df.columns]
    if missing:
        raise DataError(f"degraded_flags: segments table lacks column(s) {', '.join(missing)}")
    ctrls = set(segments_df["controller"])
    for c in (predictor, baseline):
        if c not in ctrls:
            raise DataError(f"degraded_flags: controller {c!r} not in the segments table (has {sorted(ctrls)})")
    order = list(pd.unique(segments_df["segment_id"]))
    meta_cols = [c for c in ("start_time", "hours") if c in segments_df.columns]
    out = segments_df.drop_duplicates("segment_id").set_index("segment_id")[meta_cols].reindex(order)
    for metric in METRICS:
        wide = segments_df.pivot_table(index="segment_id", columns=["controller", "axis"],
                                       values=f"g_{metric}", aggfunc="first").reindex(order)
        per_axis = []
        for axis in AXES:
            worse = (wide[(predictor, axis)] > wide[(baseline, axis)]).fillna(False).astype(bool)
            out[f"degraded_{metric}_{axis}"] = worse
            per_axis.append(worse)
        out[f"degraded_{metric}"] = per_axis[0] | per_axis[1]
    for axis in AXES:
        out[f"degraded_{axis}"] = np.logical_and.reduce([out[f"degraded_{m}_{axis}"] for m in METRICS])
    out["degraded"] = np.logical_and.reduce([out[f"degraded_{m}"] for m in METRICS])
    out.index.name = "segment_id"
    return out.reset_index()


# ------------------------------------------------------------------------ novel peaks
def _psd_db(x, ts: float, nperseg: int, fmax: float):
    from .spectra import welch_psd

    f, p = welch_psd(np.atleast_2d(np.asarray(x, dtype=np.float64)), ts, nperseg=nperseg, fmax=fmax)
    return f, 10.0 * np.log10(np.maximum(p, np.finfo(np.float64).tiny))


def _novel_from_db(f, test_db, f_ref, ref_db, excess_db: float, prominence_db: float, merge_bins: int):
    """Peaks of ``test_db`` rows that exceed ``ref_db`` (max within ``merge_bins``) by ``excess_db``."""
    from scipy.ndimage import maximum_filter1d
    from scipy.signal import find_peaks

    df = float(f[1] - f[0]) if len(f) > 1 else 1.0
    cands = []
    for a in range(test_db.shape[0]):
        ref = ref_db[min(a, ref_db.shape[0] - 1)]
        ref = maximum_filter1d(ref, size=2 * merge_bins + 1, mode="nearest")
        if len(f_ref) != len(f) or not np.allclose(f_ref, f):
            ref = np.interp(f, f_ref, ref)
        t = test_db[a]
        peaks, _ = find_peaks(t, prominence=prominence_db)
        for i in peaks:
            excess = float(t[i] - ref[i])
            if excess < excess_db:
                continue
            # parabolic interpolation of the peak in dB: sub-bin frequency
            y0, y1, y2 = t[i - 1], t[i], t[i + 1]
            den = y0 - 2.0 * y1 + y2
            shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
            cands.append((float(f[i] + np.clip(shift, -0.5, 0.5) * df), excess))
    cands.sort(key=lambda c: -c[1])
    kept: list[tuple[float, float]] = []
    for fr, ex in cands:  # union over axes: the strongest of peaks within merge_bins wins
        if all(abs(fr - k[0]) > merge_bins * df for k in kept):
            kept.append((fr, ex))
    return kept


def novel_peaks(
    test_x,
    train_x,
    ts: float,
    nperseg: int = schema_default("diagnostics.nperseg"),
    fmax: float = schema_default("diagnostics.fmax_hz"),
    excess_db: float = schema_default("diagnostics.excess_db"),
    prominence_db: float = schema_default("diagnostics.prominence_db"),
    merge_bins: int = MERGE_BINS,
    train_ts: float | None = None,
) -> list[tuple[float, float]]:
    """Spectral peaks of a test segment that the training data lacks.

    Welch PSDs (in dB) of both; a peak of the test PSD (``find_peaks`` with
    ``prominence >= prominence_db``) is novel when it exceeds the training PSD by at
    least ``excess_db``, the training PSD taken as its maximum within ``merge_bins`` bins
    (so a line that merely shifts by a bin is not novel). ``(2, n)`` inputs: both axes,
    compared axis with axis, their peaks united (peaks within ``merge_bins`` bins merged,
    the larger excess kept). Frequencies are refined by parabolic interpolation.
    Returns ``[(freq_hz, excess_db), ...]`` sorted by decreasing excess.
    """
    test_x = np.asarray(test_x, dtype=np.float64)
    train_x = np.asarray(train_x, dtype=np.float64)
    n = min(int(nperseg), test_x.shape[-1], train_x.shape[-1])
    f, tdb = _psd_db(test_x, ts, n, fmax)
    fr, rdb = _psd_db(train_x, train_ts or ts, n, fmax)
    return _novel_from_db(f, tdb, fr, rdb, excess_db, prominence_db, merge_bins)


# ---------------------------------------------------------------------- failure table
def failures_table(
    index_df: pd.DataFrame,
    segments_df: pd.DataFrame,
    cfg_diag: dict,
    predictor: str,
    baseline: str = "traditional",
) -> pd.DataFrame:
    """One row per test segment of ``index_df`` (from ``read_index``): failure flags and novel lines.

    Flags from :func:`degraded_flags`; novel peaks of the raw segment against the training
    segment (:func:`novel_peaks`, config section ``diagnostics``), written as
    semicolon-separated strings ("" if none); ``novel_line_hz_truth`` copies the index's
    ``novel_line_hz`` (synthetic ground truth) when that column exists.
    """
    from .data.segments import read_segment, train_segment

    cfg = cfg_diag  # the config's ``diagnostics`` section (validated, defaults filled)
    nperseg, fmax = int(cfg["nperseg"]), float(cfg["fmax_hz"])
    flags = degraded_flags(segments_df, predictor=predictor, baseline=baseline).set_index("segment_id")
    train = train_segment(index_df)
    test_rows = index_df[index_df["role"] == "test"]
    rows = []
    train_psd = {}
    for _, r in test_rows.iterrows():
        sid = str(r["segment_id"])
        if sid not in flags.index:
            raise DataError(f"failures_table: test segment {sid!r} has no rows in the segments table")
        seg = read_segment(r["path"], r)
        n = min(nperseg, seg.n_samples, train.n_samples)
        if (n, train.ts) not in train_psd:
            train_psd[(n, train.ts)] = _psd_db(train.xy, train.ts, n, fmax)
        f_ref, ref_db = train_psd[(n, train.ts)]
        f, tdb = _psd_db(seg.xy, seg.ts, n, fmax)
        peaks = _novel_from_db(f, tdb, f_ref, ref_db, float(cfg["excess_db"]), float(cfg["prominence_db"]), MERGE_BINS)
        fl = flags.loc[sid]
        row = {
            "segment_id": sid,
            "start_time": str(r["start_time"]),
            "hours": float(fl["hours"]) if "hours" in fl else float("nan"),
            **{f"degraded_{m}": bool(fl[f"degraded_{m}"]) for m in METRICS},
            "degraded": bool(fl["degraded"]),
            "novel_peaks_hz": ";".join(f"{p[0]:.2f}" for p in peaks),
            "novel_excess_db": ";".join(f"{p[1]:.1f}" for p in peaks),
        }
        if "novel_line_hz" in index_df.columns:
            v = pd.to_numeric(pd.Series([r["novel_line_hz"]]), errors="coerce").iloc[0]
            row["novel_line_hz_truth"] = float(v)
        rows.append(row)
    cols = FAILURE_COLUMNS + (["novel_line_hz_truth"] if "novel_line_hz" in index_df.columns else [])
    return pd.DataFrame(rows, columns=cols)


def _peak_list(value) -> list[float]:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return []
    s = str(value).strip()
    return [float(v) for v in s.split(";") if v.strip()] if s else []


def line_association(failures_df: pd.DataFrame, freq_hz: float, tol_hz: float) -> dict:
    """How a novel line at ``freq_hz`` (± ``tol_hz``) goes with the failures.

    Counts degraded (all three metrics) and good segments, and of each how many carry the
    line among their novel peaks. With ground truth (``novel_line_hz_truth``) also how
    many segments truly carry the line, how many of those were detected and degraded.
    """
    has = np.array([any(abs(p - freq_hz) <= tol_hz for p in _peak_list(v)) for v in failures_df["novel_peaks_hz"]],
                   dtype=bool)
    deg = failures_df["degraded"].astype(bool).to_numpy()
    out = {
        "freq_hz": float(freq_hz),
        "tol_hz": float(tol_hz),
        "n_segments": int(len(deg)),
        "n_degraded": int(deg.sum()),
        "n_degraded_with_line": int((deg & has).sum()),
        "n_good": int((~deg).sum()),
        "n_good_with_line": int((~deg & has).sum()),
    }
    if "degraded_rms" in failures_df.columns:
        worse = failures_df["degraded_rms"].astype(bool).to_numpy()
        out["n_worse_rms"] = int(worse.sum())
        out["n_worse_rms_with_line"] = int((worse & has).sum())
    out["frac_degraded_with_line"] = out["n_degraded_with_line"] / out["n_degraded"] if out["n_degraded"] else float("nan")
    out["frac_good_with_line"] = out["n_good_with_line"] / out["n_good"] if out["n_good"] else float("nan")
    if "novel_line_hz_truth" in failures_df.columns:
        truth = pd.to_numeric(failures_df["novel_line_hz_truth"], errors="coerce").to_numpy(dtype=np.float64)
        tr = np.isfinite(truth) & (np.abs(truth - freq_hz) <= tol_hz)
        out["n_truth"] = int(tr.sum())
        out["n_truth_detected"] = int((tr & has).sum())
        out["n_truth_degraded"] = int((tr & deg).sum())
        out["n_detected_without_truth"] = int((~tr & has).sum())
    return out


def candidate_lines(failures_df: pd.DataFrame, tol_hz: float, configured=None) -> list[float]:
    """The lines worth asking about: novel peaks found in degraded segments, plus ``configured``.

    A segment counts as degraded here when it fails (all three metrics) or is worse on RMS
    alone (``degraded_rms``, when the table has it: a line can cost RMS without a failure).
    Peaks of all such segments are clustered (neighbours within ``tol_hz`` form one
    line, reported at the cluster's median); a configured frequency (e.g. the paper's
    67.7 Hz) is added unless a found line lies within ``tol_hz`` of it. Sorted by frequency.
    """
    deg = failures_df["degraded"].astype(bool).to_numpy()
    if "degraded_rms" in failures_df.columns:
        deg = deg | failures_df["degraded_rms"].astype(bool).to_numpy()
    peaks = sorted(p for v, d in zip(failures_df["novel_peaks_hz"], deg) if d for p in _peak_list(v))
    lines, cluster = [], []
    for p in peaks:
        if cluster and p - cluster[-1] > tol_hz:
            lines.append(float(np.median(cluster)))
            cluster = []
        cluster.append(p)
    if cluster:
        lines.append(float(np.median(cluster)))
    for f in [configured] if configured is not None else []:
        if not any(abs(f - g) <= tol_hz for g in lines):
            lines.append(float(f))
    return sorted(lines)


def line_association_table(failures_df: pd.DataFrame, tol_hz: float, configured=None) -> pd.DataFrame:
    """:func:`line_association` for every :func:`candidate_lines` line, one row each.

    With no degraded segment and no configured line the table is empty (with its columns).
    """
    rows = [line_association(failures_df, f, tol_hz) for f in candidate_lines(failures_df, tol_hz, configured)]
    cols = list(line_association(failures_df, 0.0, tol_hz))
    return pd.DataFrame(rows, columns=cols)

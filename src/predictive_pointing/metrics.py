"""Jitter metrics, gains and reductions (the paper's section "Model stability").

Per segment and axis: RMS about the mean, peak-to-valley, FWHM of the position
histogram; gains ``G = metric(compensated) / metric(original)``; the paper's
``Reduction = (G_PID - G_pred) / G_PID * 100 %``; and the tables built from them
(reductions over test segments, fraction of the attainable improvement captured, drift
of the gain over the hours of the test).

Every function takes one series ``(n,)`` or both axes ``(2, n)`` (metrics along the last
axis). All metrics of one segment use the same samples for every controller and for the
raw signal (:func:`metric_rows` drops the warm-up ``[:valid_from]`` for all of them).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .config import schema_default
from .errors import DataError

AXES = ("x", "y")
METRICS = ("rms", "p2v", "fwhm")

#: columns of ``tables/segments.csv`` (and of each ``simulate/<id>.csv``), in order
SEGMENT_COLUMNS = [
    "segment_id", "start_time", "hours", "controller", "axis",
    "rms", "p2v", "fwhm", "rms_raw", "p2v_raw", "fwhm_raw", "g_rms", "g_p2v", "g_fwhm",
]

#: columns of ``tables/reductions.csv``, in order
REDUCTION_COLUMNS = [
    "predictor", "axis", "metric", "reduction_pct", "std_pct", "sem_pct", "median_pct",
    "reduction_of_mean_pct", "gain_baseline_mean", "gain_predictor_mean", "n_segments",
]


# ----------------------------------------------------------------------------- metrics
def rms(x) -> np.ndarray | float:
    """Root mean square about the mean (the jitter, not the offset), along the last axis."""
    x = np.asarray(x, dtype=np.float64)
    out = np.sqrt(np.mean((x - x.mean(axis=-1, keepdims=True)) ** 2, axis=-1))
    return float(out) if out.ndim == 0 else out


def p2v(x) -> np.ndarray | float:
    """Peak to valley, ``max - min``, along the last axis."""
    x = np.asarray(x, dtype=np.float64)
    out = x.max(axis=-1) - x.min(axis=-1)
    return float(out) if out.ndim == 0 else out


def fwhm(x, bins: int = schema_default("metrics.fwhm_bins")) -> np.ndarray | float:
    """Full width at half maximum of the position histogram, along the last axis.

    Binning: ``bins`` equal-width bins spanning ``[min(x), max(x)]`` of the series itself
    (so the resolution is ``P2V / bins``), counts taken at the bin centres. The half
    maximum is half the highest count; the width is measured between the outermost
    crossings either side of the peak (first bin from the left and last bin from the
    right whose count reaches the half maximum), each linearly interpolated between the
    neighbouring bin centres. If the edge bin is already above half maximum the
    crossing is taken at the data's edge. A constant series has FWHM 0.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim > 1:
        return np.array([fwhm(row, bins) for row in x.reshape(-1, x.shape[-1])]).reshape(x.shape[:-1])
    if bins < 3:
        raise DataError(f"fwhm: bins must be at least 3, got {bins}")
    lo, hi = float(x.min()), float(x.max())
    if not hi > lo:
        return 0.0
    counts, edges = np.histogram(x, bins=bins, range=(lo, hi))
    centres = 0.5 * (edges[:-1] + edges[1:])
    counts = counts.astype(np.float64)
    half = counts.max() / 2.0
    above = np.flatnonzero(counts >= half)
    i, j = int(above[0]), int(above[-1])
    if i == 0:
        left = lo
    else:
        c0, c1 = counts[i - 1], counts[i]
        left = centres[i - 1] + (half - c0) / (c1 - c0) * (centres[i] - centres[i - 1])
    if j == bins - 1:
        right = hi
    else:
        c0, c1 = counts[j], counts[j + 1]
        right = centres[j] + (c0 - half) / (c0 - c1) * (centres[j + 1] - centres[j])
    return float(right - left)


def _ratio(a, b):
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(b > 0, a / np.where(b > 0, b, 1.0), np.nan)
    return float(out) if out.ndim == 0 else out


def gains(comp, orig, fwhm_bins: int = schema_default("metrics.fwhm_bins")) -> dict:
    """Gains ``G = metric(comp) / metric(orig)`` for RMS, P2V and FWHM (< 1 is better).

    Returns ``{"g_rms", "g_p2v", "g_fwhm"}`` (floats for ``(n,)``, arrays for ``(2, n)``);
    NaN where the original metric is zero.
    """
    comp = np.asarray(comp, dtype=np.float64)
    orig = np.asarray(orig, dtype=np.float64)
    if comp.shape != orig.shape:
        raise DataError(f"gains: compensated shape {comp.shape} differs from original {orig.shape}")
    return {
        "g_rms": _ratio(rms(comp), rms(orig)),
        "g_p2v": _ratio(p2v(comp), p2v(orig)),
        "g_fwhm": _ratio(fwhm(comp, fwhm_bins), fwhm(orig, fwhm_bins)),
    }


def reduction_pct(g_pid, g_pred):
    """The paper's eq. (Reduction): ``(G_PID - G_pred) / G_PID * 100`` (positive = better)."""
    g_pid = np.asarray(g_pid, dtype=np.float64)
    g_pred = np.asarray(g_pred, dtype=np.float64)
    out = (g_pid - g_pred) / g_pid * 100.0
    return float(out) if out.ndim == 0 else out


# ------------------------------------------------------------------------ segment rows
def metric_rows(
    segment_id: str,
    start_time: str,
    hours: float,
    raw,
    residuals: dict,
    valid_from: int,
    fwhm_bins: int = schema_default("metrics.fwhm_bins"),
) -> list[dict]:
    """One row per controller and axis (columns :data:`SEGMENT_COLUMNS`).

    ``raw`` is the uncompensated ``(2, n)`` signal, ``residuals`` maps controller name to
    its ``(2, n)`` residual. Every metric uses samples ``[valid_from:]`` only, the same
    for every controller and for the raw signal, so gains compare like with like.
    """
    raw = np.asarray(raw, dtype=np.float64)
    if raw.ndim != 2 or raw.shape[0] != 2:
        raise DataError(f"segment {segment_id}: raw signal must have shape (2, n), got {raw.shape}")
    n = raw.shape[1]
    valid_from = int(valid_from)
    if not 0 <= valid_from < n - 1:
        raise DataError(f"segment {segment_id}: valid_from={valid_from} leaves no samples of {n}")
    r = raw[:, valid_from:]
    raw_m = {"rms": rms(r), "p2v": p2v(r), "fwhm": fwhm(r, fwhm_bins)}
    rows = []
    for name, res in residuals.items():
        res = np.asarray(res, dtype=np.float64)
        if res.shape != raw.shape:
            raise DataError(
                f"segment {segment_id}: residual of {name!r} has shape {res.shape}, expected {raw.shape}"
            )
        c = res[:, valid_from:]
        m = {"rms": rms(c), "p2v": p2v(c), "fwhm": fwhm(c, fwhm_bins)}
        for a, axis in enumerate(AXES):
            row = {
                "segment_id": str(segment_id),
                "start_time": str(start_time),
                "hours": float(hours),
                "controller": str(name),
                "axis": axis,
            }
            for k in METRICS:
                row[k] = float(m[k][a])
            for k in METRICS:
                row[f"{k}_raw"] = float(raw_m[k][a])
            for k in METRICS:
                row[f"g_{k}"] = _ratio(m[k][a], raw_m[k][a])
            rows.append(row)
    return rows


# ---------------------------------------------------------------------------- tables
def _check_columns(df: pd.DataFrame, cols, what: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise DataError(f"{what}: segments table lacks column(s) {', '.join(missing)}")


def _wide(df: pd.DataFrame, value: str) -> pd.DataFrame:
    """``(segment_id, axis) x controller`` table of one value column."""
    return df.pivot_table(index=["segment_id", "axis"], columns="controller", values=value, aggfunc="first")


def reductions(segments_df: pd.DataFrame, baseline: str = "traditional") -> pd.DataFrame:
    """Reduction vs ``baseline`` for every other controller, axis and metric.

    ``reduction_pct`` is the mean over segments of the per-segment reduction (the paper's
    "averaged over all segments": each minute counts once, and std/sem/median describe
    the same per-segment values); ``reduction_of_mean_pct`` is the reduction computed from
    the mean gains instead (the two differ when the gains vary between segments).
    Segments lacking either controller's gain are left out of that comparison.
    """
    _check_columns(segments_df, ["segment_id", "controller", "axis", "g_rms", "g_p2v", "g_fwhm"], "reductions")
    if baseline not in set(segments_df["controller"]):
        raise DataError(f"reductions: baseline controller {baseline!r} not in the segments table")
    rows = []
    others = [c for c in pd.unique(segments_df["controller"]) if c != baseline]
    for metric in METRICS:
        wide = _wide(segments_df, f"g_{metric}")
        for pred in others:
            for axis in AXES:
                if axis not in wide.index.get_level_values("axis"):
                    continue
                sub = wide.xs(axis, level="axis")[[baseline, pred]].dropna()
                if sub.empty:
                    continue
                red = reduction_pct(sub[baseline].to_numpy(), sub[pred].to_numpy())
                n = len(red)
                std = float(np.std(red, ddof=1)) if n > 1 else float("nan")
                rows.append({
                    "predictor": pred,
                    "axis": axis,
                    "metric": metric,
                    "reduction_pct": float(np.mean(red)),
                    "std_pct": std,
                    "sem_pct": std / np.sqrt(n) if n > 1 else float("nan"),
                    "median_pct": float(np.median(red)),
                    "reduction_of_mean_pct": reduction_pct(sub[baseline].mean(), sub[pred].mean()),
                    "gain_baseline_mean": float(sub[baseline].mean()),
                    "gain_predictor_mean": float(sub[pred].mean()),
                    "n_segments": int(n),
                })
    return pd.DataFrame(rows, columns=REDUCTION_COLUMNS)


CAPTURE_COLUMNS = ["predictor", "axis", "capture_mean", "capture_std", "capture_of_means", "n_segments"]


def capture_fraction(
    segments_df: pd.DataFrame, baseline: str = "traditional", oracle: str = "oracle"
) -> pd.DataFrame:
    """Fraction of the attainable RMS improvement that each controller captures.

    Per segment and axis ``(RMS_PID - RMS_pred) / (RMS_PID - RMS_oracle)``: 0 is no better
    than the traditional PID, 1 is as good as a perfect forecaster with the same PID.
    ``capture_mean`` averages the per-segment fractions; ``capture_of_means`` applies the
    formula to the mean RMS values (robust to segments where the oracle gains little).
    Empty when the oracle is absent.
    """
    _check_columns(segments_df, ["segment_id", "controller", "axis", "rms"], "capture_fraction")
    ctrls = set(segments_df["controller"])
    if baseline not in ctrls or oracle not in ctrls:
        return pd.DataFrame(columns=CAPTURE_COLUMNS)
    wide = _wide(segments_df, "rms")
    rows = []
    for pred in [c for c in pd.unique(segments_df["controller"]) if c not in (baseline, oracle)]:
        for axis in AXES:
            if axis not in wide.index.get_level_values("axis"):
                continue
            sub = wide.xs(axis, level="axis")[[baseline, pred, oracle]].dropna()
            if sub.empty:
                continue
            b, p, o = (sub[c].to_numpy() for c in (baseline, pred, oracle))
            with np.errstate(divide="ignore", invalid="ignore"):
                frac = (b - p) / (b - o)
            frac = frac[np.isfinite(frac)]
            n = len(frac)
            den = b.mean() - o.mean()
            rows.append({
                "predictor": pred,
                "axis": axis,
                "capture_mean": float(frac.mean()) if n else float("nan"),
                "capture_std": float(frac.std(ddof=1)) if n > 1 else float("nan"),
                "capture_of_means": float((b.mean() - p.mean()) / den) if den != 0 else float("nan"),
                "n_segments": int(n),
            })
    return pd.DataFrame(rows, columns=CAPTURE_COLUMNS)


DRIFT_COLUMNS = [
    "controller", "axis", "metric", "slope_per_10h", "slope_stderr_per_10h", "p_value",
    "intercept", "r_value", "gain_mean", "n_segments",
]


def gain_drift(segments_df: pd.DataFrame) -> pd.DataFrame:
    """Linear trend of each gain over the test (``scipy.stats.linregress`` of gain on hours).

    The paper claims "no upward drift" over 10 h; ``slope_per_10h`` (gain change per
    10 h), its standard error and the two-sided p-value of a zero slope test that claim.
    NaN where fewer than 3 segments or all at the same time.
    """
    from scipy.stats import linregress

    _check_columns(segments_df, ["controller", "axis", "hours", "g_rms", "g_p2v", "g_fwhm"], "gain_drift")
    rows = []
    for (ctrl, axis), grp in segments_df.groupby(["controller", "axis"], sort=False):
        for metric in METRICS:
            sub = grp[["hours", f"g_{metric}"]].dropna()
            h = sub["hours"].to_numpy(dtype=np.float64)
            g = sub[f"g_{metric}"].to_numpy(dtype=np.float64)
            row = {"controller": ctrl, "axis": axis, "metric": metric,
                   "gain_mean": float(g.mean()) if len(g) else float("nan"), "n_segments": int(len(g))}
            if len(g) >= 3 and np.ptp(h) > 0:
                fit = linregress(h, g)
                row.update(slope_per_10h=10.0 * fit.slope, slope_stderr_per_10h=10.0 * fit.stderr,
                           p_value=float(fit.pvalue), intercept=float(fit.intercept), r_value=float(fit.rvalue))
            else:
                row.update(slope_per_10h=np.nan, slope_stderr_per_10h=np.nan, p_value=np.nan,
                           intercept=np.nan, r_value=np.nan)
            rows.append(row)
    return pd.DataFrame(rows, columns=DRIFT_COLUMNS)

"""The paper's tables from the per-segment metric rows, and the failure diagnostics.

Inputs: the metric rows of every test segment (``simulate/<id>.csv``, written with
:func:`predictive_pointing.metrics.metric_rows`) and the raw segments (for the spectra).
Outputs (:func:`evaluate_tables`): segments, reductions vs the traditional PID (beside the
paper's table), capture of the attainable improvement, gain drift, failures of the
paper's controller with their novel spectral lines, the association of those lines with
the failures, and the failures of every controller.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import pandas as pd

from .errors import DataError

log = logging.getLogger(__name__)

#: the paper's table (Reduction %, Patch-MLP-driven vs traditional PID, mean of 110 minutes)
PAPER_REDUCTION = {
    ("x", "rms"): 17.2, ("x", "p2v"): 10.8, ("x", "fwhm"): 18.2,
    ("y", "rms"): 20.1, ("y", "p2v"): 12.5, ("y", "fwhm"): 21.4,
}
#: the controller every reduction and failure is measured against
BASELINE = "traditional"
#: controllers that are not a forecaster feeding the PID (never the paper's comparison by default)
NON_PREDICTIVE = ("oracle",)
FAILURES_BY_CONTROLLER_COLUMNS = ["controller", "n_segments", "n_degraded_rms", "n_degraded_p2v",
                                  "n_degraded_fwhm", "n_failures"]


def load_segment_rows(index_df, sim_dir: str | Path) -> pd.DataFrame:
    """Concatenate ``sim_dir/<id>.csv`` of the index's test segments, in index order."""
    from .metrics import SEGMENT_COLUMNS

    sim_dir = Path(sim_dir)
    frames = []
    for sid in index_df.loc[index_df["role"] == "test", "segment_id"]:
        path = sim_dir / f"{sid}.csv"
        if not path.is_file():
            raise DataError(f"{path}: simulation result of test segment {sid} not found (run the simulate stage)")
        frame = pd.read_csv(path, dtype={"segment_id": str, "start_time": str, "controller": str, "axis": str})
        missing = [c for c in SEGMENT_COLUMNS if c not in frame.columns]
        if missing:
            raise DataError(f"{path}: lacks column(s) {', '.join(missing)}")
        if frame.empty:
            raise DataError(f"{path}: no metric rows")
        frame["segment_id"] = str(sid)
        frames.append(frame[SEGMENT_COLUMNS])
    if not frames:
        raise DataError("index has no test segments to evaluate")
    return pd.concat(frames, ignore_index=True)


def paper_controller(controllers, wanted: str, predictors=()) -> str:
    """The controller compared with the paper's table: ``wanted`` if simulated, else the first
    predictive PID (a name of ``predictors``), else the first controller that is not the baseline."""
    ctrls = list(controllers)
    if wanted in ctrls:
        return wanted
    fallback = [c for c in ctrls if c in predictors] or [c for c in ctrls if c != BASELINE and c not in NON_PREDICTIVE]
    if not fallback:
        raise DataError(f"no controller to compare with {BASELINE!r} (found {ctrls})")
    log.warning("metrics.paper_controller %r not simulated; comparing %r instead", wanted, fallback[0])
    return fallback[0]


def failures_by_controller(seg: pd.DataFrame, baseline: str = BASELINE) -> pd.DataFrame:
    """Per controller: segments worse than ``baseline`` per metric (either axis) and on all three at once."""
    from .diagnostics import degraded_flags

    rows = []
    for c in pd.unique(seg["controller"]):
        if c == baseline:
            continue
        flags = degraded_flags(seg, predictor=c, baseline=baseline)
        rows.append({"controller": c, "n_segments": int(len(flags)),
                     **{f"n_degraded_{m}": int(flags[f"degraded_{m}"].sum()) for m in ("rms", "p2v", "fwhm")},
                     "n_failures": int(flags["degraded"].sum())})
    return pd.DataFrame(rows, columns=FAILURES_BY_CONTROLLER_COLUMNS)


def evaluate_tables(cfg: dict, index_df, seg: pd.DataFrame) -> dict:
    """Every table of one dataset as DataFrames, plus ``predictor`` (the paper's comparison) and ``markdown``."""
    from . import diagnostics, metrics

    ctrls = list(pd.unique(seg["controller"]))
    if BASELINE not in ctrls:
        raise DataError(f"no rows for the baseline controller {BASELINE!r} (found {ctrls})")
    predictor = paper_controller(ctrls, cfg["metrics"]["paper_controller"], cfg["predictors"])
    diag = cfg["diagnostics"]
    out = {
        "segments": seg,
        "reductions": metrics.reductions(seg, baseline=BASELINE),
        "capture": metrics.capture_fraction(seg, baseline=BASELINE),
        "drift": metrics.gain_drift(seg),
        "failures": diagnostics.failures_table(index_df, seg, diag, predictor=predictor, baseline=BASELINE),
        "failures_by_controller": failures_by_controller(seg),
    }
    out["line_association"] = diagnostics.line_association_table(out["failures"], float(diag["line_tol_hz"]),
                                                                 diag["line_hz"])
    out["predictor"] = predictor
    out["markdown"] = reductions_markdown(out, index_df, predictor)
    return out


def _pm(row, digits: int = 1) -> str:
    if row is None:
        return "n/a"
    sem = row["sem_pct"]
    s = f"{row['reduction_pct']:.{digits}f}"
    return s + (f" ± {sem:.{digits}f}" if not math.isnan(sem) else "")


def data_line(index_df, n_segments: int) -> str:
    """Which data the tables come from (synthetic data is flagged loudly)."""
    test = index_df[index_df["role"] == "test"]
    sources = sorted(set(str(s) for s in index_df["source"]))
    what = "SYNTHETIC twin, not PHELIX data" if "synthetic" in sources else "recorded data"
    return f"Data: {what} (source: {', '.join(sources)}); {n_segments} test segments of {len(test)} in the index."


def reductions_markdown(tables: dict, index_df, predictor: str, baseline: str = BASELINE) -> str:
    """The Markdown report: measured reduction beside the paper's table, then all controllers."""
    red, seg = tables["reductions"], tables["segments"]
    n_seg = seg["segment_id"].nunique()
    lookup = {(r.predictor, r.axis, r.metric): r._asdict() for r in red.itertuples(index=False)}
    names = {"rms": "RMS", "p2v": "P2V", "fwhm": "FWHM"}
    lines = [
        f"# Reduction of residuals: {predictor} vs {baseline} PID",
        "",
        data_line(index_df, n_seg),
        "",
        "Reduction = (G_PID - G_pred) / G_PID x 100 % (paper eq.), per segment, then mean ± s.e.m. over "
        "segments; positive = lower residual than the traditional PID.",
        "",
        "| | RMS | P2V | FWHM |",
        "|---|---|---|---|",
    ]
    for axis in ("x", "y"):
        cells = [_pm(lookup.get((predictor, axis, m))) for m in ("rms", "p2v", "fwhm")]
        lines.append(f"| {axis.upper()} direction, measured (%) | " + " | ".join(cells) + " |")
        lines.append(f"| {axis.upper()} direction, paper (%) | "
                     + " | ".join(f"{PAPER_REDUCTION[(axis, m)]:.1f}" for m in ("rms", "p2v", "fwhm")) + " |")
    lines += [
        "",
        f"## Every controller vs the {baseline} PID",
        "",
        "Mean ± s.e.m. of the per-segment reduction (%); in brackets the reduction of the mean gains.",
        "",
        "| controller | axis | RMS | P2V | FWHM | n |",
        "|---|---|---|---|---|---|",
    ]
    for pred in list(dict.fromkeys(red["predictor"])):
        for axis in ("x", "y"):
            rows = [lookup.get((pred, axis, m)) for m in ("rms", "p2v", "fwhm")]
            if not any(rows):
                continue
            cells = [f"{_pm(r)} ({r['reduction_of_mean_pct']:.1f})" if r else "n/a" for r in rows]
            n = max(int(r["n_segments"]) for r in rows if r)
            lines.append(f"| {pred} | {axis} | " + " | ".join(cells) + f" | {n} |")
    cap = tables.get("capture")
    if cap is not None and len(cap):
        lines += ["", "## Fraction of the attainable RMS improvement (oracle = 1)", "",
                  "| controller | axis | mean over segments | of the means |", "|---|---|---|---|"]
        for r in cap.itertuples(index=False):
            lines.append(f"| {r.predictor} | {r.axis} | {r.capture_mean:.3f} | {r.capture_of_means:.3f} |")
    fbc = tables.get("failures_by_controller")
    if fbc is not None and len(fbc):
        lines += ["", f"## Segments worse than the {baseline} PID, per controller (either axis)", "",
                  "| controller | segments | worse RMS | worse P2V | worse FWHM | all three |", "|---|---|---|---|---|---|"]
        for r in fbc.itertuples(index=False):
            lines.append(f"| {r.controller} | {r.n_segments} | {r.n_degraded_rms} | {r.n_degraded_p2v} | "
                         f"{r.n_degraded_fwhm} | {r.n_failures} |")
    fail, assoc = tables.get("failures"), tables.get("line_association")
    if fail is not None:
        n_deg = int(fail["degraded"].sum())
        lines += ["", f"## Failures of {predictor}", "",
                  f"{n_deg} of {len(fail)} test segments degraded on all three metrics ({predictor} gain above "
                  f"the {baseline} gain on either axis, for RMS, P2V and FWHM)."]
        for m in ("rms", "p2v", "fwhm"):
            lines.append(f"- worse {names[m]}: {int(fail[f'degraded_{m}'].sum())} segments")
        if assoc is not None and len(assoc):
            lines += ["", "Spectral lines absent from training (found in degraded segments, or configured):", "",
                      "| line (Hz) | failures with it | worse-RMS segments with it | other segments with it |",
                      "|---|---|---|---|"]
            for a in assoc.to_dict("records"):
                worse = (f"{a['n_worse_rms_with_line']} of {a['n_worse_rms']}" if "n_worse_rms" in a else "n/a")
                lines.append(f"| {a['freq_hz']:.2f} ± {a['tol_hz']:g} | {a['n_degraded_with_line']} of {a['n_degraded']} | "
                             f"{worse} | {a['n_good_with_line']} of {a['n_good']} |")
    return "\n".join(lines) + "\n"

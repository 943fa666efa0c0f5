"""The paper's tables from the per-segment metric rows, and the failure diagnostics.

Inputs: the metric rows of every test segment (``simulate/<id>.csv``, written with
:func:`predictive_pointing.metrics.metric_rows`) and the raw segments (for the spectra).
Outputs (:func:`evaluate_tables`): segments, reductions vs the traditional PID (beside the
paper's table), capture of the attainable improvement, gain drift, failures of the
paper's controller with their novel spectral lines, the association of those lines with
the failures, and the failures of every controller. With the minimum-variance bound
(:mod:`predictive_pointing.bound`, ``tables/bound.csv``): each controller's fraction of the
attainable RMS reduction (PID -> bound) in ``reductions.csv`` / ``.md``, and the flags of a
controller under the bound in some minute (``diagnostics/under_bound.csv``).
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
#: columns of diagnostics/under_bound.csv
UNDER_BOUND_COLUMNS = ["segment_id", "controller", "axis", "rms", "bound_rms", "ratio", "note"]
#: controllers that may beat a stationary bound (they adapt within the minute), by name part
ADAPTIVE_PARTS = ("adaptive", "supervised", "retrained")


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


def segment_bound(seg, valid_from: int, control_dir: str | Path, cfg: dict) -> pd.DataFrame:
    """One segment's rows of ``tables/bound.csv`` (h from ``control_dir/pid.json``'s latency, the
    config's ``bound.order``); the simulate stage writes them to ``simulate/bound/<id>.csv``."""
    from .bound import BOUND_COLUMNS, bound_horizon, bound_rows
    from .control.registry import read_pid_info

    latency = int(read_pid_info(Path(control_dir) / "pid.json")["timing"]["latency_samples"])
    rows = bound_rows(seg.segment_id, seg.xy, valid_from, bound_horizon(latency), int(cfg["bound"]["order"]))
    return pd.DataFrame(rows, columns=BOUND_COLUMNS)


def bound_table(index_df, sim_dir: str | Path, latency_samples: int, order: int) -> pd.DataFrame:
    """``tables/bound.csv``: the h-step bound (``h = latency_samples + 1``) of every test segment and axis.

    The samples are the metrics': ``[valid_from:]``, with ``valid_from`` read from the segment's
    ``simulate/<id>.npz`` (that one array only). A segment's rows come from ``simulate/bound/<id>.csv``
    where the simulate stage wrote them for the same ``h`` and ``order`` (read back exactly), else
    they are computed here.
    """
    import numpy as np

    from .bound import BOUND_COLUMNS, bound_horizon, bound_rows
    from .data.segments import read_segment

    h = bound_horizon(latency_samples)
    frames, rows = [], []
    for _, r in index_df[index_df["role"] == "test"].iterrows():
        sid = str(r["segment_id"])
        done = Path(sim_dir) / "bound" / f"{sid}.csv"
        if done.is_file():
            b = pd.read_csv(done, dtype={"segment_id": str})  # pandas parses floats exactly (round trip; tested)
            if list(b.columns) == BOUND_COLUMNS and len(b) == 2 and (b["h"] == h).all() and (b["order"] == order).all():
                frames.append(b)
                continue
        npz = Path(sim_dir) / f"{sid}.npz"
        try:
            with np.load(npz, allow_pickle=False) as z:
                valid_from = int(z["valid_from"])
        except (OSError, KeyError, ValueError) as exc:
            raise DataError(f"{npz}: simulation result with valid_from expected ({exc})") from None
        frames.append(pd.DataFrame(bound_rows(sid, read_segment(r["path"], r).xy, valid_from, h, order),
                                   columns=BOUND_COLUMNS))
    if not frames:
        return pd.DataFrame(rows, columns=BOUND_COLUMNS)
    return pd.concat(frames, ignore_index=True)[BOUND_COLUMNS]


def _bound_joined(seg: pd.DataFrame, bound: pd.DataFrame) -> pd.DataFrame:
    """Segments rows with the bound of their segment and axis; checks that both count the same samples."""
    import numpy as np

    b = bound[["segment_id", "axis", "bound_rms", "rms_raw"]].rename(columns={"rms_raw": "bound_rms_raw"})
    j = seg.merge(b, on=["segment_id", "axis"], how="inner")
    if len(j) == 0:
        raise DataError("bound: no segment of tables/segments.csv has a bound row")
    if not np.allclose(j["rms_raw"], j["bound_rms_raw"], rtol=1e-9, atol=0.0):
        bad = j.loc[~np.isclose(j["rms_raw"], j["bound_rms_raw"], rtol=1e-9, atol=0.0), "segment_id"].iloc[0]
        raise DataError(f"bound: segment {bad}: the bound's raw RMS differs from tables/segments.csv "
                        "(not the same samples; was valid_from read from another run?)")
    return j


def attainable_fraction(seg: pd.DataFrame, bound: pd.DataFrame, baseline: str = BASELINE) -> pd.DataFrame:
    """Per controller and axis: the fraction of the attainable RMS reduction it captures.

    Per segment ``(rms_PID - rms_c) / (rms_PID - bound_rms)`` (1: at the bound, 0: no better than
    the PID); ``attainable_fraction`` is its mean over segments, ``attainable_of_means`` the same
    formula on the mean RMS values; ``attainable_pct`` the bound's own reduction vs the PID.
    """
    import numpy as np

    j = _bound_joined(seg, bound)
    base = j[j["controller"] == baseline][["segment_id", "axis", "rms"]].rename(columns={"rms": "rms_base"})
    j = j.merge(base, on=["segment_id", "axis"])
    rows = []
    for (c, axis), g in j[j["controller"] != baseline].groupby(["controller", "axis"], sort=False):
        den = g["rms_base"] - g["bound_rms"]
        frac = ((g["rms_base"] - g["rms"]) / den.where(den > 0)).dropna()
        dm = g["rms_base"].mean() - g["bound_rms"].mean()
        rows.append({"predictor": c, "axis": axis, "metric": "rms",
                     "attainable_fraction": float(frac.mean()) if len(frac) else float("nan"),
                     "attainable_of_means": float((g["rms_base"].mean() - g["rms"].mean()) / dm) if dm > 0 else float("nan"),
                     "attainable_pct": float(np.mean(100.0 * den / g["rms_base"]))})
    return pd.DataFrame(rows, columns=["predictor", "axis", "metric", "attainable_fraction", "attainable_of_means",
                                       "attainable_pct"])


def under_bound(seg: pd.DataFrame, bound: pd.DataFrame, tolerance: float) -> pd.DataFrame:
    """Rows where a controller's RMS is below ``bound_rms x (1 - tolerance)``, with why that can be.

    The oracle sees the future; an adaptive controller may beat a stationary bound; the
    traditional PID's own horizon is shorter (bound.py); anything else is flagged as a suspected bug.
    """
    j = _bound_joined(seg, bound)
    hit = j[j["rms"] < j["bound_rms"] * (1.0 - float(tolerance))]

    def note(c: str) -> str:
        if c == "oracle":
            return "oracle: sees the future"
        if c == BASELINE:
            return "traditional PID: its horizon floor(delay/Ts) + 1 is shorter than the bound's"
        if any(part in c for part in ADAPTIVE_PARTS):
            return "adaptive: may beat a stationary bound"
        return "SUSPECT: a causal LTI controller under the bound (a bug, or the bound's order too low)"

    out = pd.DataFrame({"segment_id": hit["segment_id"], "controller": hit["controller"], "axis": hit["axis"],
                        "rms": hit["rms"], "bound_rms": hit["bound_rms"], "ratio": hit["rms"] / hit["bound_rms"],
                        "note": [note(c) for c in hit["controller"]]}, columns=UNDER_BOUND_COLUMNS)
    for r in out.itertuples(index=False):
        if r.note.startswith("SUSPECT"):
            log.warning("segment %s axis %s: %s RMS %.4g is under the bound %.4g", r.segment_id, r.axis,
                        r.controller, r.rms, r.bound_rms)
    return out.reset_index(drop=True)


def evaluate_tables(cfg: dict, index_df, seg: pd.DataFrame, bound: pd.DataFrame | None = None) -> dict:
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
    if bound is not None:
        out["bound"] = bound
        att = attainable_fraction(seg, bound)
        out["attainable"] = att
        out["reductions"] = out["reductions"].merge(att, on=["predictor", "axis", "metric"], how="left")
        out["under_bound"] = under_bound(seg, bound, float(cfg.get("bound", {}).get("tolerance", 0.01)))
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
    att, bound = tables.get("attainable"), tables.get("bound")
    if att is not None and len(att):
        b = bound.iloc[0]
        lines += ["", "## Fraction of the attainable RMS reduction (traditional PID = 0, minimum-variance bound = 1)", "",
                  f"The bound: the least-squares {int(b['h'])}-step prediction error of each minute itself (order "
                  f"{int(b['order'])}, in-sample optimism ~{100 * b['optimism']:.2g} % of the error variance; "
                  "docs/lqg_and_bound.md). "
                  "Attainable: the bound's mean reduction vs the PID.", "",
                  "| controller | axis | mean over segments | of the means | attainable (%) |", "|---|---|---|---|---|"]
        for r in att.itertuples(index=False):
            lines.append(f"| {r.predictor} | {r.axis} | {r.attainable_fraction:.3f} | {r.attainable_of_means:.3f} | "
                         f"{r.attainable_pct:.1f} |")
        ub = tables.get("under_bound")
        if ub is not None and len(ub):
            lines += ["", f"Under the bound in some minute ({len(ub)} rows, diagnostics/under_bound.csv):", ""]
            for (c, note), g in ub.groupby(["controller", "note"], sort=False):
                lines.append(f"- {c}: {g['segment_id'].nunique()} segments ({note})")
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

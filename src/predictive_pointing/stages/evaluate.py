"""Stage ``evaluate``: the paper's tables from the per-segment simulation results.

Reads ``simulate/<id>.csv`` of every test segment of the index (metric rows written by
the simulate stage with :func:`predictive_pointing.metrics.metric_rows`) and the raw
segments (for the spectra), never the large ``simulate/<id>.npz``. Writes
``tables/segments.csv``, ``tables/reductions.csv`` + ``.md`` (beside the paper's table),
``tables/capture.csv``, ``tables/drift.csv``, ``diagnostics/failures.csv`` and
``diagnostics/line_association.csv``.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)

#: the paper's table (Reduction %, Patch-MLP-driven vs traditional PID, mean of 110 minutes)
PAPER_REDUCTION = {
    ("x", "rms"): 17.2, ("x", "p2v"): 10.8, ("x", "fwhm"): 18.2,
    ("y", "rms"): 20.1, ("y", "p2v"): 12.5, ("y", "fwhm"): 21.4,
}
BASELINE = "traditional"
PREDICTOR = "patchmlp"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "evaluate",
        help="tables of gains, reductions (beside the paper's), capture, drift and failure diagnostics",
        description=__doc__,
    )
    add_config_argument(p)
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--sim-dir", required=True, help="folder of simulate/<id>.csv (e.g. results/synthetic/simulate)")
    p.add_argument("--out-dir", required=True, help="results folder; writes tables/ and diagnostics/ in it")
    p.add_argument("--predictor", default=PREDICTOR, help="predictive controller compared in the paper table and failures")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = load_config(args.config)
    out = main(cfg, args.index, args.sim_dir, args.out_dir, predictor=args.predictor)
    for path in out.values():
        print(path)
    return 0


def load_segment_rows(index_df, sim_dir: str | Path):
    """Concatenate ``sim_dir/<id>.csv`` of the index's test segments, in index order."""
    import pandas as pd

    from ..errors import DataError
    from ..metrics import SEGMENT_COLUMNS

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


def main(
    cfg: dict,
    index: str | Path,
    sim_dir: str | Path,
    out_dir: str | Path,
    predictor: str = PREDICTOR,
    baseline: str = BASELINE,
) -> dict:
    """Evaluate one dataset; returns ``{name: path}`` of the files written."""
    import pandas as pd

    from .. import diagnostics, metrics
    from ..data.segments import read_index
    from ..errors import DataError
    from ..io import write_csv, write_text

    out_dir = Path(out_dir)
    index_df = read_index(index)
    seg = load_segment_rows(index_df, sim_dir)
    ctrls = list(pd.unique(seg["controller"]))
    if baseline not in ctrls:
        raise DataError(f"{sim_dir}: no rows for the baseline controller {baseline!r} (found {ctrls})")
    if predictor not in ctrls:
        others = [c for c in ctrls if c not in (baseline, "oracle", "feedforward")]
        if not others:
            raise DataError(f"{sim_dir}: no predictive controller to compare with {baseline!r} (found {ctrls})")
        log.warning("predictor %r not simulated; comparing %r instead", predictor, others[0])
        predictor = others[0]

    red = metrics.reductions(seg, baseline=baseline)
    cap = metrics.capture_fraction(seg, baseline=baseline)
    drift = metrics.gain_drift(seg)
    fail = diagnostics.failures_table(index_df, seg, cfg.get("diagnostics", {}), predictor=predictor, baseline=baseline)
    assoc = diagnostics.line_association(fail)

    paths = {
        "segments": out_dir / "tables" / "segments.csv",
        "reductions": out_dir / "tables" / "reductions.csv",
        "reductions_md": out_dir / "tables" / "reductions.md",
        "capture": out_dir / "tables" / "capture.csv",
        "drift": out_dir / "tables" / "drift.csv",
        "failures": out_dir / "diagnostics" / "failures.csv",
        "line_association": out_dir / "diagnostics" / "line_association.csv",
    }
    write_csv(paths["segments"], seg)
    write_csv(paths["reductions"], red)
    write_csv(paths["capture"], cap)
    write_csv(paths["drift"], drift)
    write_csv(paths["failures"], fail)
    write_csv(paths["line_association"], pd.DataFrame([assoc]))
    write_text(paths["reductions_md"], reductions_markdown(red, index_df, seg, predictor, baseline, cap, fail, assoc))
    log.info("evaluated %d test segments, controllers %s", seg["segment_id"].nunique(), ctrls)
    return paths


def _pm(row, digits: int = 1) -> str:
    import math

    if row is None:
        return "n/a"
    sem = row["sem_pct"]
    s = f"{row['reduction_pct']:.{digits}f}"
    return s + (f" ± {sem:.{digits}f}" if not math.isnan(sem) else "")


def data_line(index_df, n_segments: int) -> str:
    """Which data the tables come from (synthetic data is flagged loudly)."""
    test = index_df[index_df["role"] == "test"]
    sources = sorted(set(str(s) for s in index_df["source"]))
    if "synthetic" in sources:
        what = "SYNTHETIC twin, not PHELIX data"
    else:
        what = "recorded data"
    return f"Data: {what} (source: {', '.join(sources)}); {n_segments} test segments of {len(test)} in the index."


def reductions_markdown(red, index_df, seg, predictor, baseline, cap=None, fail=None, assoc=None) -> str:
    """The Markdown report: measured reduction beside the paper's table, then all controllers."""
    n_seg = seg["segment_id"].nunique()
    lookup = {(r.predictor, r.axis, r.metric): r._asdict() for r in red.itertuples(index=False)}
    names = {"rms": "RMS", "p2v": "P2V", "fwhm": "FWHM"}
    lines = [
        f"# Reduction of residuals: {predictor}-driven PID vs {baseline} PID",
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
    if cap is not None and len(cap):
        lines += ["", "## Fraction of the attainable RMS improvement (oracle = 1)", "",
                  "| controller | axis | mean over segments | of the means |", "|---|---|---|---|"]
        for r in cap.itertuples(index=False):
            lines.append(f"| {r.predictor} | {r.axis} | {r.capture_mean:.3f} | {r.capture_of_means:.3f} |")
    if fail is not None and assoc is not None:
        lines += [
            "",
            "## Failures",
            "",
            f"{assoc['n_degraded']} of {assoc['n_segments']} test segments degraded on all three metrics "
            f"({predictor} gain above the {baseline} gain on either axis, for RMS, P2V and FWHM); "
            f"{assoc['n_degraded_with_line']} of them carry a novel line at {assoc['freq_hz']:g} ± {assoc['tol_hz']:g} Hz, "
            f"as do {assoc['n_good_with_line']} of the {assoc['n_good']} other segments.",
        ]
        for m in ("rms", "p2v", "fwhm"):
            lines.append(f"- worse {names[m]}: {int(fail[f'degraded_{m}'].sum())} segments")
    return "\n".join(lines) + "\n"

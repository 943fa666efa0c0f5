"""Every paper figure of one dataset from its results folder (formats: docs/ARCHITECTURE.md)."""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataError
from ..results import degraded_ids, load_simulation, novel_peaks, read_events, read_table, showcase_id

log = logging.getLogger(__name__)

#: stable figure names (each written as <name>.png and <name>.pdf)
FIGURES = (
    "mirror_step", "trajectories", "distribution", "psd_linear", "psd_log", "psd_raw",
    "gains_over_time", "failure_spectra", "allan", "cumulative_rms", "bode",
    "prediction_error", "predictor_comparison", "adaptation", "bound",
)
BASELINE = "traditional"


def make_figures(results_dir: str | os.PathLike, index_csv: str | os.PathLike,
                 out_dir: str | os.PathLike, cfg: dict) -> list[Path]:
    """Write every figure of :data:`FIGURES` (PNG + PDF) to ``out_dir``; return the paths."""
    from ..control.mirror import step_response, mirror_tf
    from ..control.pid import PIDGains, pid_tf
    from ..data.segments import read_index, read_segment
    from ..spectra import cumulative_rms
    from . import adaptation, comparison, control_figs, distribution, failures as ffig, gains, prediction_error
    from . import spectra_figs, timeseries

    results = Path(results_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    index = read_index(index_csv)
    synthetic = bool((index["source"].astype(str) == "synthetic").any())
    units = str(index["units"].dropna().iloc[0]) if index["units"].notna().any() else ""
    from ..config import load_config
    from ..evaluation import paper_controller

    cfg = load_config(cfg)
    diag, ctl = cfg["diagnostics"], cfg["control"]
    nperseg, fmax = int(diag["nperseg"]), float(diag["fmax_hz"])
    sid = showcase_id(index, float(cfg["figures"]["showcase_after_min"]))
    sim = load_simulation(results / "simulate" / f"{sid}.npz")
    predictive = paper_controller(sim["controllers"], cfg["metrics"]["paper_controller"], cfg["predictors"])
    row = index.set_index("segment_id").loc[sid]
    ts = sim["ts"] if np.isfinite(sim["ts"]) else float(row["ts_s"])
    v0 = sim["valid_from"]
    res = sim["residual"]
    hours = (pd.to_datetime(row["start_time"], utc=True)
             - pd.to_datetime(index.loc[index["role"] == "train", "start_time"].iloc[0], utc=True))
    when = f"segment {sid}, {hours.total_seconds() / 3600:.2f} h after training" if pd.notna(hours) else f"segment {sid}"
    log.info("showcase: %s", when)
    shown = {"raw": sim["raw"], **{c: res[c] for c in (BASELINE, predictive) if c in res}}
    paths: list[Path] = []

    def stem(name):
        return out / name

    f_hz, zeta = float(ctl["mirror"]["f_hz"]), float(ctl["mirror"]["zeta"])
    t_step, y_step = step_response(f_hz, zeta, ts)
    paths += control_figs.plot_mirror_step(t_step, y_step, stem("mirror_step"), f_hz, zeta, synthetic)

    paths += timeseries.plot_trajectories(ts, sim["raw"], res, stem("trajectories"), controllers=(BASELINE, predictive),
                                          valid_from=v0,
                                          units=units, title=f"Beam-centre trajectories ({when})",
                                          synthetic=synthetic)
    paths += distribution.plot_distribution(sim["raw"], res, stem("distribution"), valid_from=v0,
                                            controllers=(BASELINE, predictive), units=units, synthetic=synthetic)

    valid = {k: v[:, v0:] for k, v in shown.items()}
    f, psds = spectra_figs.compute_psds(valid, ts, nperseg, fmax)
    paths += spectra_figs.plot_psd(f, psds, stem("psd_linear"), log=False, fmax=fmax, units=units,
                                   synthetic=synthetic)
    paths += spectra_figs.plot_psd(f, psds, stem("psd_log"), log=True, fmax=fmax, units=units,
                                   synthetic=synthetic)
    paths += spectra_figs.plot_psd(f, {"raw": psds["raw"]}, stem("psd_raw"), log=True, fmax=fmax,
                                   units=units, title="Power spectral density of the uncontrolled beam jitter",
                                   synthetic=synthetic)
    paths += spectra_figs.plot_allan(None, spectra_figs.compute_allan(valid, ts), stem("allan"),
                                     units=units, synthetic=synthetic)
    crms = {k: cumulative_rms(f, p)[1] for k, p in psds.items() if k != "raw"}
    paths += spectra_figs.plot_cumulative_rms(f, crms, stem("cumulative_rms"), fmax=fmax, units=units,
                                              synthetic=synthetic)

    segments = read_table(results / "tables" / "segments.csv", "tables/segments.csv")
    fail_path = results / "diagnostics" / "failures.csv"
    fails = read_table(fail_path, "diagnostics/failures.csv")
    paths += gains.plot_gains_over_time(segments, stem("gains_over_time"), fails, controllers=(BASELINE, predictive),
                                        synthetic=synthetic)

    bad = degraded_ids(fails)
    by_id = index.set_index("segment_id")
    train_row = index[index["role"] == "train"].iloc[0]

    def minute(s):
        r = by_id.loc[s]
        return read_segment(r["path"], {**r.to_dict(), "segment_id": s}).xy

    tests = [str(s) for s in index.loc[index["role"] == "test", "segment_id"]]
    good_ids = [s for s in tests if s not in set(bad)]
    good_ids = [good_ids[i] for i in np.unique(np.linspace(0, len(good_ids) - 1, min(len(good_ids), 24)).astype(int))] \
        if good_ids else []  # at most 24 good minutes, evenly spread, make the band
    # the degraded minutes; where none is, those with a novel line; else the showcase minute
    with_line = [str(s) for s, v in zip(fails["segment_id"], fails.get("novel_peaks_hz", [None] * len(fails)))
                 if pd.notna(v) and str(v).strip()]
    shown_ids, kind = (bad, "degraded") if bad else (with_line, "novel-line") if with_line else ([sid], "showcase")
    good_ids = [s for s in good_ids if s not in set(shown_ids)]
    spectra = ffig.failure_spectra(read_segment(train_row["path"], train_row).xy,
                                   {s: minute(s) for s in shown_ids[:ffig.MAX_DEGRADED_SHOWN]},
                                   {s: minute(s) for s in good_ids}, ts, nperseg=nperseg, fmax=fmax)
    spectra.update(n_degraded=len(shown_ids), kind=kind)
    peaks = novel_peaks(fails, shown_ids) or ([float(diag["line_hz"])] if diag["line_hz"] is not None else [])
    paths += ffig.plot_failure_spectra(spectra, stem("failure_spectra"), lines_hz=tuple(peaks),
                                       excess_db=float(diag["excess_db"]), fmax=fmax, units=units, synthetic=synthetic)

    pid_path = results / "control" / "pid.json"
    if pid_path.is_file():
        import json

        gains_ = PIDGains.from_dict(json.loads(pid_path.read_text()))
    else:
        p = ctl["pid"]
        gains_ = PIDGains(p["kp"], p["ki"], p["kd"])
        log.warning("%s not found: Bode plot with the config's PID gains", pid_path)
    paths += control_figs.plot_bode(mirror_tf(f_hz, zeta, ts), pid_tf(gains_, ts), stem("bode"), ts,
                                    synthetic=synthetic)

    truth = sim["raw"]
    fc_path = results / "forecasts" / f"{sid}.npz"
    # the paper's forecaster if it is one, else the first configured predictor
    forecaster = predictive if predictive in cfg["predictors"] else cfg["predictors"][0]
    pred = None
    if fc_path.is_file():  # forecast[:, k] estimates d[k] (any lead)
        with np.load(fc_path, allow_pickle=False) as z:
            if forecaster in z.files:
                pred = z[forecaster].astype(np.float64)
    if pred is None:
        raise DataError(f"{fc_path}: no {forecaster!r} forecast for the showcase segment")
    delayed_sig = prediction_error.delayed(truth, ts, float(ctl["delay_ms"]) * 1e-3)
    paths += prediction_error.plot_prediction_error(ts, truth, pred, delayed_sig, stem("prediction_error"),
                                                    valid_from=v0, units=units,
                                                    delay_ms=float(ctl["delay_ms"]), name=forecaster,
                                                    synthetic=synthetic)

    # the minute where the static feedforward (else the paper's controller) fares worst vs the PID
    worst = adaptation.worst_minute(segments, "feedforward") or adaptation.worst_minute(segments, predictive) or sid
    wsim = load_simulation(results / "simulate" / f"{worst}.npz")
    events = read_events(results, worst)
    switches = events.loc[events["controller"] == "supervised", "sample"].astype(int).tolist() if len(events) else []
    paths += adaptation.plot_adaptation(ts, wsim["raw"], wsim["residual"], stem("adaptation"),
                                        active=wsim["extra"].get("supervised_active"), switches=switches,
                                        valid_from=wsim["valid_from"], units=units, synthetic=synthetic,
                                        title=f"Segment {worst}: where the static filter fares worst vs the PID")

    red = read_table(results / "tables" / "reductions.csv", "tables/reductions.csv")
    paths += comparison.plot_predictor_comparison(red, stem("predictor_comparison"), synthetic=synthetic)

    from .bound import plot_bound

    bound_path = results / "tables" / "bound.csv"  # absent or empty: the gains alone (bound.enabled false)
    bound = read_table(bound_path, "tables/bound.csv") if bound_path.is_file() else None
    paths += plot_bound(segments, bound, stem("bound"), synthetic=synthetic)
    return paths

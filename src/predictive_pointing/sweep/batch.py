"""One sweep point in one job: every test segment simulated, then the evaluate stage's tables.

A sweep of 9 points over 110 test segments would be 990 two-second Snakemake jobs if each
segment were its own job; here one job loops over the segments of a point, calling the
same per-segment simulation as the simulate stage, and keeps only the metric rows
(``<point>/simulate/<id>.csv``: the columns of ``tables/segments.csv``); the residual
arrays (1.5 GB per point on the full data) are not written. The point's tables then come
from the evaluate stage's own code, so a point's ``tables/reductions.csv`` is what the
pipeline would write for that configuration.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

log = logging.getLogger(__name__)


def simulate_segment(cfg: dict, seg, forecasts: dict, warmup: int, control_dir, models_dir=None):
    """The pipeline's per-segment simulation of every configured controller (thin wrapper: one import to adapt)."""
    from ..simulation import simulate_segment as _simulate_segment

    return _simulate_segment(cfg, seg, forecasts, warmup, control_dir, models_dir)


def segment_rows(seg, sim, train_start: str, fwhm_bins: int) -> list[dict]:
    """The segment's rows of ``tables/segments.csv`` (thin wrapper, as above)."""
    from ..simulation import segment_metric_rows

    return segment_metric_rows(seg, sim, train_start, fwhm_bins)


def read_forecasts(path, n):
    """The simulate stage's reader of ``forecasts/<id>.npz`` (thin wrapper, as above)."""
    from ..simulation import read_forecasts as _read_forecasts

    return _read_forecasts(path, n)


def evaluate(cfg: dict, index, sim_dir, out_dir) -> dict:
    """The evaluate stage's tables of a folder of per-segment metric rows (thin wrapper, as above)."""
    from ..stages.evaluate import main as _evaluate

    return _evaluate(cfg, index, sim_dir, out_dir)


def simulate_point(cfg: dict, index, forecasts_dir, control_dir, models_dir, out_dir, point: str, params: dict) -> dict:
    """Simulate every test segment of ``index`` for one point and write its tables; return the paths.

    ``forecasts_dir`` holds ``<id>.npz`` of the point's horizon (shared by every point
    with that horizon), ``control_dir`` the point's ``pid.json`` and ``feedforward.npz``,
    ``models_dir`` the models of that horizon (for controllers that load one).
    Writes ``out_dir/simulate/<id>.csv`` per test segment, then the evaluate stage's
    ``out_dir/tables/*`` and ``out_dir/diagnostics/*``, and ``out_dir/point.json``
    (``point`` name and its ``params``, read by the aggregation).
    """
    import pandas as pd

    from ..data.segments import read_index, read_segment
    from ..errors import DataError
    from ..io import write_csv, write_json

    out_dir, forecasts_dir = Path(out_dir), Path(forecasts_dir)
    sim_dir = out_dir / "simulate"
    idx = read_index(index)
    train_start = str(idx[idx["role"] == "train"].iloc[0]["start_time"])
    test = idx[idx["role"] == "test"]
    if test.empty:
        raise DataError(f"{index}: no test segments to simulate")
    fwhm_bins = int(cfg["metrics"]["fwhm_bins"])
    t0 = time.perf_counter()
    for _, row in test.iterrows():
        seg = read_segment(row["path"], row)
        fc, warmup = read_forecasts(forecasts_dir / f"{seg.segment_id}.npz", seg.xy.shape[1])
        sim = simulate_segment(cfg, seg, fc, warmup, control_dir, models_dir)
        write_csv(sim_dir / f"{seg.segment_id}.csv", pd.DataFrame(segment_rows(seg, sim, train_start, fwhm_bins)))
    log.info("point %s: %d test segments simulated in %.1f s", point, len(test), time.perf_counter() - t0)
    paths = evaluate(cfg, index, sim_dir, out_dir)
    paths["point"] = out_dir / "point.json"
    write_json(paths["point"], {"point": str(point), "params": dict(params)})
    return paths

"""Stage ``simulate``: every configured controller on one segment (CLI wrapper).

The controllers, their timing and warm-up rules are described in
:mod:`predictive_pointing.simulation` and :mod:`predictive_pointing.control.controllers`.
Timing, mirror and gains come from ``--control-dir``'s ``pid.json`` (written by ``tune``),
so every segment uses exactly what was tuned. Writes ``--out`` (``.npz``: ``raw`` and one
``residual_<c>`` per controller, float32; the mirror position is ``raw - residual``), the
same path with ``.csv`` (that segment's metric rows, ``metrics.metric_rows``) and
``events/<id>.csv`` beside it (switches and updates of the time-varying controllers).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)



def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate the traditional PID, the predictive PIDs and the feedforward on one segment",
        description=__doc__,
    )
    add_config_argument(p)
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--forecasts", required=True, help="forecasts of the segment (results/<name>/forecasts/<id>.npz)")
    p.add_argument("--control-dir", required=True, help="folder with pid.json and feedforward.npz (tune stage)")
    p.add_argument("--segment", required=True, help="segment id")
    p.add_argument("--out", required=True, help="output .npz (the metric rows go to the same path with .csv)")
    p.add_argument("--models-dir", default=None, help="trained models (forecasters; controllers that load their own)")
    p.add_argument("--forecast", action="store_true",
                   help="first forecast the segment with every predictor into --forecasts (needs --models-dir): "
                        "one process for both stages, as the workflow runs it")
    p.add_argument("--threads", type=int, default=None, help="torch threads for --forecast (default: model.threads)")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = load_config(args.config)
    if args.forecast:
        from ..errors import ConfigError
        from . import forecast

        if not args.models_dir:
            raise ConfigError("simulate --forecast needs --models-dir")
        forecast.main(cfg, args.index, args.models_dir, segment=args.segment, out=args.forecasts, threads=args.threads)
    out = main(cfg, args.index, args.forecasts, args.control_dir, args.segment, args.out, args.models_dir)
    for path in out.values():
        print(path)
    return 0


def main(
    cfg: dict | str,
    index: str | Path,
    forecasts: str | Path,
    control_dir: str | Path,
    segment: str,
    out: str | Path,
    models_dir: str | Path | None = None,
) -> dict:
    """Simulate every controller on ``segment``; write ``out`` (.npz), its ``.csv`` and events; return the paths."""
    import time

    import pandas as pd

    from ..data.segments import read_index, read_segment
    from ..errors import DataError
    from ..io import write_csv, write_npz
    from ..simulation import read_forecasts, segment_arrays, segment_events, segment_metric_rows, simulate_segment

    cfg = load_config(cfg)
    idx = read_index(index)
    rows = idx[idx["segment_id"] == str(segment)]
    if rows.empty:
        raise DataError(f"{index}: no segment {segment!r}")
    row = rows.iloc[0]
    seg = read_segment(row["path"], row)
    train_start = str(idx[idx["role"] == "train"].iloc[0]["start_time"])
    fc, warmup = read_forecasts(forecasts, seg.xy.shape[1])
    t0 = time.perf_counter()
    sim = simulate_segment(cfg, seg, fc, warmup, control_dir, models_dir)
    log.info("segment %s: %d controllers on %d samples in %.3f s (valid_from %d)", segment, len(sim.controllers),
             seg.xy.shape[1], time.perf_counter() - t0, sim.valid_from)
    out = Path(out)
    paths = {"npz": out, "csv": out.with_suffix(".csv"), "events": out.parent / "events" / f"{out.stem}.csv"}
    rows = segment_metric_rows(seg, sim, train_start, int(cfg["metrics"]["fwhm_bins"]))
    write_npz(out, **segment_arrays(seg.xy, sim, seg.ts))
    write_csv(paths["csv"], pd.DataFrame(rows))
    write_csv(paths["events"], segment_events(sim, seg.segment_id))
    return paths

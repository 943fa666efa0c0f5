"""Stage ``simulate``: every configured controller on one segment (CLI wrapper).

The controllers, their timing and warm-up rules are described in
:mod:`predictive_pointing.simulation` and :mod:`predictive_pointing.control.controllers`.
Timing, mirror and gains come from ``--control-dir``'s ``pid.json`` (written by ``tune``),
so every segment uses exactly what was tuned. Writes ``--out`` (``.npz``: ``raw`` and one
``residual_<c>`` per controller, float32; the mirror position is ``raw - residual``), the
same path with ``.csv`` (that segment's metric rows, ``metrics.metric_rows``) and
``events/<id>.csv`` beside it (switches and updates of the time-varying controllers) and, for a
test segment with ``bound.enabled``, ``bound/<id>.csv`` (its rows of ``tables/bound.csv``: computed
here, in the parallel batches, rather than in the serial evaluate stage).

Batched (as the workflow runs it): ``--segments A B ... --sim-dir D --forecasts-dir F
--manifest M.json`` forecasts and simulates several segments in one process, loading the
models once, and writes exactly the files that one job per segment would write
(``F/<id>.npz``, ``D/<id>.npz``, ``D/<id>.csv``, ``D/events/<id>.csv``); the manifest lists
them (the workflow's marker of a finished batch).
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
    p.add_argument("--forecasts", default=None, help="forecasts of the segment (results/<name>/forecasts/<id>.npz)")
    p.add_argument("--control-dir", required=True, help="folder with pid.json and feedforward.npz (tune stage)")
    p.add_argument("--segment", default=None, help="segment id")
    p.add_argument("--out", default=None, help="output .npz (the metric rows go to the same path with .csv)")
    p.add_argument("--segments", nargs="+", default=None,
                   help="batch: these segment ids in one process (with --sim-dir, --forecasts-dir, --manifest)")
    p.add_argument("--sim-dir", default=None, help="batch: folder of <id>.npz/.csv and events/<id>.csv")
    p.add_argument("--forecasts-dir", default=None, help="batch: folder of the forecasts <id>.npz")
    p.add_argument("--manifest", default=None, help="batch: JSON listing the files written (written last)")
    p.add_argument("--models-dir", default=None, help="trained models (forecasters; controllers that load their own)")
    p.add_argument("--forecast", action="store_true",
                   help="first forecast the segment with every predictor into --forecasts (needs --models-dir): "
                        "one process for both stages, as the workflow runs it")
    p.add_argument("--threads", type=int, default=None, help="torch threads for --forecast (default: model.threads)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import ConfigError

    cfg = load_config(args.config)
    if args.segments:
        if not (args.sim_dir and args.forecasts_dir and args.manifest):
            raise ConfigError("simulate --segments needs --sim-dir, --forecasts-dir and --manifest")
        main_batch(cfg, args.index, args.segments, args.control_dir, args.sim_dir, args.forecasts_dir,
                   models_dir=args.models_dir, forecast=args.forecast, threads=args.threads, manifest=args.manifest)
        print(args.manifest)
        return 0
    if not (args.segment and args.out and args.forecasts):
        raise ConfigError("simulate: give --segment, --forecasts and --out (or --segments for a batch)")
    if args.forecast:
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
    from ..data.segments import read_index

    cfg = load_config(cfg)
    return simulate_one(cfg, read_index(index), index, forecasts, control_dir, segment, out, models_dir)


def simulate_one(cfg: dict, idx, index, forecasts, control_dir, segment: str, out, models_dir=None) -> dict:
    """:func:`main` on an index already read (``idx``); a batch calls it once per segment."""
    import time

    import pandas as pd

    from ..data.segments import read_segment
    from ..errors import DataError
    from ..io import write_csv, write_npz
    from ..simulation import read_forecasts, segment_arrays, segment_events, segment_metric_rows, simulate_segment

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
    if cfg["bound"]["enabled"] and str(row["role"]) == "test":  # the evaluate stage reads it (evaluation.bound_table)
        from ..evaluation import segment_bound

        paths["bound"] = out.parent / "bound" / f"{out.stem}.csv"
        write_csv(paths["bound"], segment_bound(seg, sim.valid_from, control_dir, cfg))
    return paths


def main_batch(
    cfg: dict | str,
    index: str | Path,
    segments: list[str],
    control_dir: str | Path,
    sim_dir: str | Path,
    forecasts_dir: str | Path,
    models_dir: str | Path | None = None,
    forecast: bool = True,
    threads: int | None = None,
    manifest: str | Path | None = None,
) -> dict:
    """Forecast (with ``forecast``) and simulate ``segments`` in this process; return id -> paths.

    Writes per segment exactly what :func:`main` (and ``forecast --segment``) write, in the
    same way, so a batch and one job per segment give identical files; the forecasters are
    loaded once for the batch. ``manifest`` (written last) lists the files per segment.
    """
    import time

    from ..data.segments import read_index
    from ..errors import ConfigError
    from ..io import write_json
    from . import forecast as forecast_stage

    cfg = load_config(cfg)
    idx = read_index(index)
    sim_dir, forecasts_dir = Path(sim_dir), Path(forecasts_dir)
    cache: dict = {}
    written: dict = {}
    seconds: dict = {}
    if forecast and not models_dir:
        raise ConfigError("simulate --forecast needs --models-dir")
    for segment in segments:
        t0 = time.perf_counter()
        fc_path = forecasts_dir / f"{segment}.npz"
        if forecast:
            forecasters = forecast_stage.load_forecasters(cfg, models_dir, segment=segment, threads=threads, cache=cache)
            forecast_stage.forecast_segment(idx, segment, forecasters, fc_path, index=index)
        paths = simulate_one(cfg, idx, index, fc_path, control_dir, segment, sim_dir / f"{segment}.npz", models_dir)
        written[str(segment)] = {"forecasts": str(fc_path), **{k: str(v) for k, v in paths.items()}}
        seconds[str(segment)] = round(time.perf_counter() - t0, 3)
        log.info("segment %s done in %.2f s", segment, seconds[str(segment)])
    if manifest is not None:
        write_json(manifest, {"segments": [str(s) for s in segments], "files": written, "seconds": seconds})
    return written

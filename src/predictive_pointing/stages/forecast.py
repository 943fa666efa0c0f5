"""Stage ``forecast``: every predictor's forecast of one segment, or the validation table.

``predictive-pointing forecast --config C --index I --models-dir DIR --segment ID --out F.npz``
writes one float32 ``(2, n)`` array per predictor of ``predictors`` plus ``oracle``, and
``warmup`` (the largest warm-up). With ``--validation-table OUT.csv`` instead of
``--segment/--out`` it writes the validation MSE of all predictors on the training segment.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from .. import config as config_mod

log = logging.getLogger(__name__)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "forecast", help="forecast one segment with every predictor (or write the validation table)",
        description="Run every configured predictor (plus the oracle) over one segment.",
    )
    config_mod.add_config_argument(p)
    p.add_argument("--index", required=True, help="prepared segment index (data/index.csv)")
    p.add_argument("--models-dir", required=True, help="folder with patchmlp.pt / linear.npz")
    p.add_argument("--segment", default=None, help="segment id to forecast")
    p.add_argument("--out", default=None, help="output .npz (with --segment)")
    p.add_argument("--validation-table", default=None, help="write the validation MSE table (CSV) instead")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: model.threads)")
    p.add_argument("--method", choices=("fast", "plain"), default="fast", help="Patch-MLP batch path (default fast)")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = config_mod.load_config(args.config)
    main(cfg, args.index, args.models_dir, segment=args.segment, out=args.out, threads=args.threads,
         method=args.method, validation_table=args.validation_table)
    return 0


def predictor_names(cfg: dict) -> list[str]:
    """The config's predictors, in order, with ``oracle`` appended once."""
    names = list(dict.fromkeys(cfg["predictors"]))
    return names if "oracle" in names else names + ["oracle"]


def main(
    cfg: dict,
    index: str | os.PathLike,
    models_dir: str | os.PathLike,
    segment: str | None = None,
    out: str | os.PathLike | None = None,
    threads: int | None = None,
    method: str = "fast",
    validation_table: str | os.PathLike | None = None,
) -> Path:
    """Write the forecasts of ``segment`` to ``out`` (or the validation table); return the path."""
    from ..data.segments import read_index, train_segment
    from ..errors import ConfigError
    from ..forecast.registry import validation_table as make_table
    from ..io import write_csv

    if (validation_table is None) == (segment is None or out is None):
        raise ConfigError("forecast: give either --segment and --out, or --validation-table")
    cfg = config_mod.load_config(cfg)
    section = cfg["model"]
    frame = read_index(index)
    forecasters = load_forecasters(cfg, models_dir, segment=segment, method=method, threads=threads)
    if validation_table is not None:
        seg = train_segment(frame)
        table = make_table(seg.xy, seg.ts, forecasters, float(section["val_fraction"]))
        write_csv(validation_table, table)
        log.info("validation table of %d predictors -> %s", len(table), validation_table)
        return Path(validation_table)
    return forecast_segment(frame, segment, forecasters, out, index=index)


def forecast_segment(frame, segment: str, forecasters: dict, out: str | os.PathLike, index="index") -> Path:
    """Forecast ``segment`` of the index ``frame`` with the loaded ``forecasters``; write ``out``.

    ``out`` holds one float32 ``(2, n)`` array per forecaster and ``warmup`` (the largest).
    Loading the forecasters once and calling this per segment is what a batched job does.
    """
    import numpy as np

    from ..data.segments import read_segment
    from ..errors import DataError
    from ..io import write_npz

    rows = frame[frame["segment_id"] == str(segment)]
    if rows.empty:
        raise DataError(f"{index}: no segment with id {segment!r}")
    row = rows.iloc[0]
    seg = read_segment(row["path"], row)
    arrays = {n: f.predict(seg.xy).astype(np.float32) for n, f in forecasters.items()}
    warmup = max(f.warmup for f in forecasters.values())
    write_npz(out, warmup=np.int64(warmup), **arrays)
    log.info("forecasts of %s (%s) -> %s", segment, ", ".join(forecasters), out)
    return Path(out)


def load_forecasters(cfg: dict, models_dir: str | os.PathLike, segment: str | None = None, method: str = "fast",
                     threads: int | None = None, cache: dict | None = None) -> dict:
    """Every predictor of ``cfg`` (plus the oracle) for ``segment``, name -> Forecaster.

    ``cache`` (a dict kept across the segments of one batch) keeps the forecasters that do not
    depend on the segment, so a batch loads each model file once; ``patchmlp_retrained``
    (the model the retrain plan puts in force for the segment) is loaded per segment.
    """
    from ..forecast.registry import load_forecaster

    names = predictor_names(cfg)
    section = cfg["model"]
    if any(n.startswith("patchmlp") for n in names):
        import torch

        torch.set_num_threads(int(threads or section["threads"]))
    out = {}
    for n in names:
        if cache is not None and n in cache:
            out[n] = cache[n]
            continue
        out[n] = load_forecaster(n, cfg, models_dir, method=method, device=section["device"], segment_id=segment)
        if cache is not None and n != "patchmlp_retrained":
            cache[n] = out[n]
    return out

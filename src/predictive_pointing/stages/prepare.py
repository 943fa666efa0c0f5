"""Stage ``prepare``: turn any data source into the canonical segment folder.

``synthetic`` generates the PHELIX twin; ``local`` reads a folder of recordings;
``rodare`` reads the files that ``fetch`` downloaded (same loader as ``local``, with the
columns, time unit and decimal separator of ``data.columns``/``time_unit``/``decimal``). The
index is written last, so a folder without ``index.csv`` is never taken for finished.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

from ..config import add_config_argument, load_config
from ..errors import ConfigError

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "prepare",
        help="make the canonical segment folder (index.csv + segments/*.npz) from the configured source",
        description=__doc__,
    )
    add_config_argument(p)
    p.add_argument("--out", required=True, help="dataset folder to write (e.g. results/synthetic/data)")
    p.add_argument("--raw", default=None, help="folder of downloaded/raw recordings (rodare, local); default data.path")
    p.add_argument("--min-samples", type=int, default=None,
                   help="refuse segments shorter than this (default: model.window + model.horizon)")
    p.add_argument("--jobs", type=int, default=1, help="processes for generating synthetic segments")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = load_config(args.config)
    index = main(cfg, args.out, raw=args.raw, jobs=args.jobs, min_samples=args.min_samples)
    print(index)
    return 0


def _synthetic_one(args):
    from ..data import synthetic

    params, number, train = args
    return synthetic.generate_segment(params, number, train_segment=train)


def main(cfg: dict, out: str | Path, raw: str | Path | None = None, jobs: int = 1,
         min_samples: int | None = None) -> Path:
    """Prepare the dataset of ``cfg['data']`` into ``out``; return the index path.

    ``cfg``: anything :func:`load_config` takes (it is validated and completed here).
    """
    from ..data.segments import write_index, write_segment

    cfg = load_config(cfg)
    data = cfg["data"]
    source = data["source"]
    out = Path(out)
    train = int(data["train_segment"])
    if min_samples is None:
        min_samples = int(cfg["model"]["window"]) + int(cfg["model"]["horizon"])

    if source == "synthetic":
        from ..data import synthetic

        n = int(data["synthetic"]["n_segments"])
        if train >= n:
            raise ConfigError(f"data.train_segment ({train}) must be < data.synthetic.n_segments ({n})")
        params = synthetic.SyntheticParams.from_config(data["synthetic"], train_segment=train)
        segments = _generate(params, train, jobs)
    elif source in ("local", "rodare"):
        from ..data import local

        folder = raw or data["path"]
        if not folder:
            raise ConfigError(f"data.path: a folder of recordings is required for data.source {source!r}")
        segments = local.load_folder(
            folder, train_segment=train, min_samples=min_samples, source=source,
            provenance_prefix=f"rodare record {data['rodare']['record']}: " if source == "rodare" else "",
            options=local.ReadOptions.from_config(data),
        )
    else:  # the schema already refuses this
        raise ConfigError(f"data.source: unknown source {source!r}")

    created = not (out / "segments").exists()
    try:
        rows = []
        for seg in segments:
            if seg.n_samples < min_samples:
                raise ConfigError(
                    f"segment {seg.segment_id}: {seg.n_samples} samples, fewer than one window plus the horizon ({min_samples})"
                )
            rows.append(seg.index_row(write_segment(out, seg)))
            log.debug("wrote %s (%d samples)", seg.segment_id, seg.n_samples)
        return write_index(out, rows)
    except BaseException:
        if created:
            shutil.rmtree(out / "segments", ignore_errors=True)
        raise


def _generate(params, train: int, jobs: int):
    """Generate every synthetic segment, in order, with ``jobs`` processes."""
    tasks = [(params, i, train) for i in range(params.n_segments)]
    if jobs <= 1:
        return [_synthetic_one(t) for t in tasks]
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(_synthetic_one, tasks))

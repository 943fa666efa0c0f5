"""Stage ``figures``: every paper figure of one dataset (PNG + PDF) from its results folder.

Writes ``<out-dir>/<name>.png`` and ``.pdf`` for each name of
:data:`predictive_pointing.figures.make_all.FIGURES`.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser("figures", help="every paper figure (PNG + PDF) of one dataset",
                       description=__doc__)
    add_config_argument(p)
    p.add_argument("--results-dir", required=True, help="results folder of the dataset (e.g. results/synthetic)")
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--out-dir", required=True, help="where the figures go (e.g. results/synthetic/figures)")
    p.set_defaults(func=run)


def run(args) -> int:
    for path in main(load_config(args.config), args.results_dir, args.index, args.out_dir):
        print(path)
    return 0


def main(cfg: dict, results_dir: str | Path, index: str | Path, out_dir: str | Path) -> list[Path]:
    """Write every figure; return the paths written."""
    from ..figures.make_all import make_figures

    paths = make_figures(results_dir, index, out_dir, cfg)
    log.info("wrote %d figure files to %s", len(paths), out_dir)
    return paths

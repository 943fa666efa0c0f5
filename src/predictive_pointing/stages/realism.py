"""Stage ``realism``: the robustness table over sensing x sensor noise x mirror-model error, and its figure.

Simulates every controller (traditional PID, predictive PIDs with their forecasters rerun on
what the loop gives them, the oracle, the config's ``controllers``) on ``realism.segments``
test segments (first ``realism.duration_s`` seconds) for the reference condition (upstream,
no noise, exact mirror) and each grid point; see :mod:`predictive_pointing.realism`.
Writes ``--out`` (``tables/realism.csv``) and ``--figure`` (``.png`` and ``.pdf``).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "realism",
        help="robustness table: every controller vs the PID with downstream sensing, sensor noise, mirror error",
        description=__doc__,
    )
    add_config_argument(p)
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--control-dir", required=True, help="folder with pid.json and feedforward.npz (tune stage)")
    p.add_argument("--models-dir", required=True, help="trained forecasters (results/<name>/models)")
    p.add_argument("--out", required=True, help="output table (results/<name>/tables/realism.csv)")
    p.add_argument("--figure", required=True, help="figure path (results/<name>/figures/realism.png; .pdf beside)")
    p.set_defaults(func=run)


def run(args) -> int:
    out = main(load_config(args.config), args.index, args.control_dir, args.models_dir, args.out, args.figure)
    for path in out.values():
        print(path)
    return 0


def main(cfg: dict | str, index: str | Path, control_dir: str | Path, models_dir: str | Path, out: str | Path,
         figure: str | Path) -> dict:
    """Build the realism table and figure; return the paths written."""
    import time

    from ..figures.realism import plot_realism
    from ..io import write_csv
    from ..realism import realism_table

    cfg = load_config(cfg)
    t0 = time.perf_counter()
    table, _rows, synthetic = realism_table(cfg, index, control_dir, models_dir)
    log.info("realism: %d rows in %.1f s", len(table), time.perf_counter() - t0)
    out = Path(out)
    write_csv(out, table)
    figs = plot_realism(table, figure, synthetic=synthetic)
    return {"table": out, **{p.suffix[1:]: p for p in figs}}

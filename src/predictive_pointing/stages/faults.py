"""Stage ``faults``: every controller under each sensor fault and the windup check, ``tables/faults.csv``.

On ``faults.segments`` test segments (evenly spaced in time, the first ``faults.duration_s``
seconds of each), each fault of ``faults.inject`` is injected on its own and every controller
(the traditional PID, one predictive PID per forecaster rerun on what the sensor delivers,
the oracle, ``faults.controllers``) is simulated with the actuator and the detector; then the
windup check (a stroke of ``windup.stroke_p2v`` x the raw minute's P2V, a step of
``windup.step_p2v`` x P2V held ``hold_ms``) with a PID without anti-windup beside the others.
See :mod:`predictive_pointing.control.faults` and docs/faults.md. Writes ``--out`` and
``--figure`` (``.png`` and ``.pdf``) and ``--summary`` (means per fault and controller).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser("faults", help="every controller under sensor faults and a saturating mirror (tables/faults.csv)",
                       description=__doc__)
    add_config_argument(p)
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--control-dir", required=True, help="folder with pid.json and feedforward.npz (tune stage)")
    p.add_argument("--models-dir", required=True, help="trained forecasters (results/<name>/models)")
    p.add_argument("--out", required=True, help="output table (results/<name>/tables/faults.csv)")
    p.add_argument("--summary", default=None, help="means per fault and controller (default: <out>_summary.csv)")
    p.add_argument("--figure", required=True, help="figure path (results/<name>/figures/faults.png; .pdf beside)")
    p.set_defaults(func=run)


def run(args) -> int:
    out = main(load_config(args.config), args.index, args.control_dir, args.models_dir, args.out, args.figure,
               args.summary)
    for path in out.values():
        print(path)
    return 0


def main(cfg: dict | str, index, control_dir, models_dir, out, figure, summary_out=None) -> dict:
    """Build the faults table, its summary and figure; return the paths written."""
    import pandas as pd

    from ..control import faults as F
    from ..figures.faults import plot_faults
    from ..io import write_csv

    cfg = load_config(cfg)
    rows, synthetic = F.study(cfg, index, control_dir, models_dir)
    table = pd.DataFrame(rows, columns=F.COLUMNS)
    out = Path(out)
    summary_out = Path(summary_out) if summary_out else out.with_name(out.stem + "_summary.csv")
    write_csv(out, table)
    write_csv(summary_out, F.summary(table))
    figs = plot_faults(table, figure, synthetic=synthetic)
    return {"table": out, "summary": summary_out, **{p.suffix[1:]: p for p in figs}}

"""Stage ``evaluate``: the paper's tables from the per-segment simulation results.

Reads ``simulate/<id>.csv`` of every test segment of the index (metric rows written by
the simulate stage with :func:`predictive_pointing.metrics.metric_rows`) and the raw
segments (for the spectra), never the large ``simulate/<id>.npz``. Writes
``tables/segments.csv``, ``tables/reductions.csv`` + ``.md`` (beside the paper's table),
``tables/capture.csv``, ``tables/drift.csv``, ``diagnostics/failures.csv``,
``diagnostics/line_association.csv`` and ``diagnostics/failures_by_controller.csv``
(the logic lives in :mod:`predictive_pointing.evaluation`), and ``tables/adaptation_events.csv``
from ``simulate/events/`` (:mod:`predictive_pointing.adaptation_events`). With ``--control-dir`` and
``bound.enabled``: ``tables/bound.csv`` (the minimum-variance h-step bound, h from
``pid.json``'s timing), the attainable-reduction columns of ``reductions.csv`` and
``diagnostics/under_bound.csv``.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)

#: files written under ``--out-dir``: table name -> relative path
OUTPUTS = {
    "segments": "tables/segments.csv",
    "reductions": "tables/reductions.csv",
    "capture": "tables/capture.csv",
    "drift": "tables/drift.csv",
    "failures": "diagnostics/failures.csv",
    "line_association": "diagnostics/line_association.csv",
    "failures_by_controller": "diagnostics/failures_by_controller.csv",
    "adaptation_events": "tables/adaptation_events.csv",  # per segment: refits, guard trips, switches
}
#: written with the bound (``--control-dir``, ``bound.enabled``)
BOUND_OUTPUTS = {"bound": "tables/bound.csv", "under_bound": "diagnostics/under_bound.csv"}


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
    p.add_argument("--control-dir", default=None, help="control folder (pid.json): computes the bound tables")
    p.set_defaults(func=run)


def run(args) -> int:
    out = main(load_config(args.config), args.index, args.sim_dir, args.out_dir, args.control_dir)
    for path in out.values():
        print(path)
    return 0


def main(cfg: dict, index: str | Path, sim_dir: str | Path, out_dir: str | Path,
         control_dir: str | Path | None = None) -> dict:
    """Evaluate one dataset; returns ``{name: path}`` of the files written."""
    import time

    from ..control.registry import read_pid_info
    from ..data.segments import read_index
    from ..evaluation import bound_table, evaluate_tables, load_segment_rows
    from ..io import write_csv, write_text

    cfg = load_config(cfg)
    out_dir = Path(out_dir)
    index_df = read_index(index)
    bound = None
    if control_dir is not None and cfg["bound"]["enabled"]:
        t0 = time.process_time()
        latency = int(read_pid_info(Path(control_dir) / "pid.json")["timing"]["latency_samples"])
        bound = bound_table(index_df, sim_dir, latency, int(cfg["bound"]["order"]))
        log.info("bound (h = %d, order %d) of %d segments in %.2f s CPU", latency + 1, cfg["bound"]["order"],
                 bound["segment_id"].nunique(), time.process_time() - t0)
    tables = evaluate_tables(cfg, index_df, load_segment_rows(index_df, sim_dir), bound=bound)
    from ..adaptation_events import adaptation_table

    tables["adaptation_events"] = adaptation_table(index_df, sim_dir)
    if control_dir is not None and bound is None:  # bound.enabled false: the rule's files, empty
        import pandas as pd

        from ..bound import BOUND_COLUMNS
        from ..evaluation import UNDER_BOUND_COLUMNS

        tables["bound"], tables["under_bound"] = pd.DataFrame(columns=BOUND_COLUMNS), pd.DataFrame(columns=UNDER_BOUND_COLUMNS)
    outputs = dict(OUTPUTS, **(BOUND_OUTPUTS if control_dir is not None else {}))
    paths = {name: out_dir / rel for name, rel in outputs.items()}
    for name, path in paths.items():
        write_csv(path, tables[name])
    paths["reductions_md"] = out_dir / "tables" / "reductions.md"
    write_text(paths["reductions_md"], tables["markdown"])
    log.info("evaluated %d test segments, controllers %s; paper comparison: %s",
             tables["segments"]["segment_id"].nunique(), list(tables["segments"]["controller"].unique()),
             tables["predictor"])
    return paths

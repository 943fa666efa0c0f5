"""Stage ``sweep``: one design-space point in one job, and the sweep's summary and heat maps.

``predictive-pointing sweep point --config C --index I --forecasts-dir F --control-dir D
--models-dir M --out-dir P --point NAME --params JSON`` simulates every test segment of the index for one
point (its tuned PID and feedforward in ``D``, the forecasts of its horizon in ``F``) and
writes the evaluate stage's tables into ``P`` plus ``P/point.json``.

``predictive-pointing sweep summary --config C --out summary.csv --figures-dir DIR P1 P2 ...``
collects the point folders into ``summary.csv`` and draws one heat map per controller
(reduction vs the traditional PID over delay x mirror natural frequency, break-even
contour) as ``DIR/heatmap_<controller>.png`` / ``.pdf``.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="simulate one sweep point in one job, or summarise a sweep", description=__doc__)
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    pt = actions.add_parser("point", help="every test segment of one point, then its tables")
    add_config_argument(pt)
    pt.add_argument("--index", required=True, help="segment index (results/<name>/data/index.csv)")
    pt.add_argument("--forecasts-dir", required=True, help="folder of <id>.npz forecasts of the point's horizon")
    pt.add_argument("--control-dir", required=True, help="the point's tune folder (pid.json, feedforward.npz)")
    pt.add_argument("--models-dir", required=True, help="the models of the point's horizon (results/<name>/models, ...)")
    pt.add_argument("--out-dir", required=True, help="the point's folder (results/<name>/sweep/<point>)")
    pt.add_argument("--point", required=True, help="the point's name")
    pt.add_argument("--params", required=True, help="the point's parameters as JSON ({dotted key: value})")
    pt.set_defaults(func=run)
    sm = actions.add_parser("summary", help="summary.csv and heat maps of the sweep's point folders")
    add_config_argument(sm)
    sm.add_argument("--out", required=True, help="summary CSV (results/<name>/sweep/summary.csv)")
    sm.add_argument("--figures-dir", required=True, help="folder of the heat maps")
    sm.add_argument("points", nargs="+", help="point folders")
    sm.set_defaults(func=run)


def run(args) -> int:
    import json

    from ..errors import ConfigError

    cfg = load_config(args.config)
    if args.action == "point":
        try:
            params = json.loads(args.params)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"--params: not valid JSON ({exc})") from None
        out = main_point(cfg, args.index, args.forecasts_dir, args.control_dir, args.models_dir, args.out_dir,
                         args.point, params)
    else:
        out = main_summary(cfg, args.points, args.out, args.figures_dir)
    for path in out.values():
        print(path)
    return 0


def main_point(cfg: dict, index, forecasts_dir, control_dir, models_dir, out_dir, point: str, params: dict) -> dict:
    """One point: :func:`predictive_pointing.sweep.batch.simulate_point`."""
    from ..sweep.batch import simulate_point

    return simulate_point(load_config(cfg), index, forecasts_dir, control_dir, models_dir, out_dir, point, params)


def main_summary(cfg: dict, point_dirs, out, figures_dir) -> dict:
    """``summary.csv`` and one heat map per controller; returns ``{name: path}``."""
    from ..io import write_csv
    from ..sweep.aggregate import summary_table
    from ..sweep.heatmap import plot_controller
    from ..sweep.points import DELAY_KEY, FREQ_KEY

    cfg = load_config(cfg)
    table = summary_table(point_dirs)
    paths = {"summary": Path(out)}
    write_csv(out, table)
    base = {DELAY_KEY: cfg["control"]["delay_ms"], FREQ_KEY: cfg["control"]["mirror"]["f_hz"]}
    synthetic = cfg["data"]["source"] == "synthetic"
    for controller in dict.fromkeys(table["controller"]):
        png, _ = plot_controller(table, controller, cfg["sweep"]["metric"], base,
                                 Path(figures_dir) / f"heatmap_{controller}", synthetic=synthetic)
        paths[f"heatmap_{controller}"] = png
    log.info("sweep of %d points, controllers %s", table["point"].nunique(), list(dict.fromkeys(table["controller"])))
    return paths

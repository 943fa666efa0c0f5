"""Stage ``bench``: plain vs fast inference, training, streaming and controller simulation.

Writes ``bench.json`` and ``bench.md`` (a Markdown table) into ``--out`` (default
``results/bench``); see :mod:`predictive_pointing.benchmarks`. ``--quick`` makes every size
small (seconds; for tests), ``--workflow CONFIGFILE`` also times the whole workflow
(``snakemake --cores 2`` from empty results), ``--bundles DIR`` the round trip of every
exported controller bundle in ``DIR`` (``predictive-pointing export``'s folder) through the
service. The streaming ``latency_p99_ms`` is what
``control.use_measured_latency`` takes as the model latency.
"""

from __future__ import annotations

import logging

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="benchmark plain vs fast inference, training, streaming and controller simulation",
        description=__doc__,
    )
    add_config_argument(p)
    p.add_argument("--out", default="results/bench", help="output folder (default: results/bench)")
    p.add_argument("--quick", action="store_true", help="small sizes (a smoke test, seconds)")
    p.add_argument("--workflow", default=None, metavar="CONFIGFILE",
                   help="also run the whole workflow with this config from empty results and time it")
    p.add_argument("--workflow-dir", default=None, metavar="DIR",
                   help="folder of the workflow's Snakefile for --workflow (default: the current directory)")
    p.add_argument("--repeats", type=int, default=5, help="repeats per measurement; medians are reported (default 5)")
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads for batch inference and training, both ways alike (default 1; 0: model.threads)")
    p.add_argument("--trainer-quality", type=float, default=None, metavar="SECONDS",
                   help="also train plain and fast (model.epochs each) on SECONDS of the synthetic training "
                        "segment and compare their best validation MSE and wall time (slow)")
    p.add_argument("--simulation-of", default=None, metavar="RESULTS_DIR",
                   help="also time simulate + evaluate of every test segment of a finished run (e.g. results/synthetic)")
    p.add_argument("--bundles", default=None, metavar="EXPORT_DIR",
                   help="also serve and replay every bundle in this folder (e.g. results/quick/export): round trip "
                        "and the service's compute per controller")
    from ..benchmarks import SECTIONS

    p.add_argument("--sections", default=None,
                   help=f"comma-separated subset of {','.join(SECTIONS)} (default: all)")
    p.set_defaults(func=run)


def run(args) -> int:
    main(args.config, args.out, quick=args.quick, workflow=args.workflow, repeats=args.repeats,
         threads=args.threads or None, trainer_quality_s=args.trainer_quality, simulation_of=args.simulation_of,
         sections=tuple(args.sections.split(",")) if args.sections else None, workflow_dir=args.workflow_dir,
         bundles_of=args.bundles)
    return 0


def main(config=None, out: str = "results/bench", *, quick: bool = False, workflow=None, repeats: int = 5,
         threads: int | None = 1, trainer_quality_s: float | None = None,
         sections: tuple[str, ...] | None = None, simulation_of=None, workflow_dir=None, bundles_of=None) -> dict:
    """Run the benchmark with ``config`` (path, JSON string or dict); return the results dict."""
    from pathlib import Path

    from ..benchmarks import run_bench
    from ..errors import ConfigError

    if int(repeats) < 1:
        raise ConfigError(f"--repeats must be >= 1, got {repeats}")
    cfg = load_config(config)
    from ..benchmarks import SECTIONS

    bad = sorted(set(sections or ()) - set(SECTIONS))
    if bad:
        raise ConfigError(f"--sections: unknown section(s) {', '.join(bad)} (expected some of {', '.join(SECTIONS)})")
    if bundles_of is not None and not any(Path(bundles_of).glob("*/manifest.json")):
        raise ConfigError(f"--bundles {bundles_of}: no <controller>/manifest.json there (run predictive-pointing export)")
    res = run_bench(cfg, out, quick=quick, repeats=repeats, workflow=workflow, threads=threads,
                    trainer_quality_s=trainer_quality_s, sections=sections, simulation_of=simulation_of,
                    workflow_dir=workflow_dir, bundles_of=bundles_of)
    for name in ("bench.json", "bench.md"):
        print(Path(out) / name)
    return res

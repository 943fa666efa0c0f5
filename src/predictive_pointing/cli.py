"""Command line: ``predictive-pointing <stage> ...``, one subcommand per pipeline stage.

Each stage lives in :mod:`predictive_pointing.stages` and exposes ``add_parser(subparsers)``
(which registers its subcommand and sets ``func``) and a ``main(...)`` with plain arguments
that the rule, the tests and a user all call. Heavy imports happen inside ``main``. Every
stage runs with :func:`allocator.keep_freed_memory` (fewer page faults, the same numbers).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from .allocator import keep_freed_memory
from .errors import PointingError

#: stage modules (``stages/<name>.py``), in pipeline order; the subcommand is the name with
#: ``-`` for ``_`` (``train_control`` -> ``train-control``)
STAGES = ["fetch", "prepare", "summary", "train", "retrain", "forecast", "tune", "train_control", "simulate",
          "evaluate", "realism", "faults", "figures", "record", "bench", "sweep", "export", "serve", "replay"]


def subcommand(stage: str) -> str:
    """The subcommand of a stage module."""
    return stage.replace("_", "-")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="predictive-pointing",
        description="Predictive beam-pointing stabilisation: every stage of the Snakemake workflow, by hand.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="stage", required=True, metavar="STAGE")
    for name in STAGES:
        try:
            module = importlib.import_module(f".stages.{name}", __package__)
        except ModuleNotFoundError as exc:  # a stage not yet built is simply absent
            if exc.name and exc.name.endswith(f"stages.{name}"):
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    keep_freed_memory()
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args) or 0)
    except PointingError as exc:
        print(f"predictive-pointing {args.stage}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

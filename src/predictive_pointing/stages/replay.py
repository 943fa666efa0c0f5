"""Stage ``replay``: stream a recorded segment through a running ``serve`` and compare with the simulation.

Reports the largest difference between the service's commands and the simulation's
(``simulate_controllers``, forecasters live in float64) for the same segment, the round-trip
distribution (p50 / p99 / p99.9) and the frames that missed ``Ts``, plus the service's own
compute statistics. See :mod:`predictive_pointing.deploy.replay` and docs/bench.md.
"""

from __future__ import annotations

from pathlib import Path

from ..config import add_config_argument, load_config, results_name


def add_parser(sub) -> None:
    p = sub.add_parser("replay", help="replay a recorded segment through a running controller service",
                       description=__doc__)
    add_config_argument(p)
    p.add_argument("--results", default=None, help="results folder (default: results/<data.name>)")
    p.add_argument("--segment", required=True, help="segment id")
    p.add_argument("--controller", required=True, help="the controller the service runs")
    p.add_argument("--endpoint", default="tcp://127.0.0.1:5555", help="the service's endpoint")
    p.add_argument("--pace", choices=["ts", "asap"], default="ts", help="one frame per Ts, or as fast as it answers")
    p.add_argument("--bundle", default=None,
                   help="the bundle the service runs: with actuator limits, the expected commands use the stroke "
                        "centre it states (actuator.centre: mean is fixed at the training mean at export)")
    p.add_argument("--out", default=None, help="write the report here (.json)")
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    cfg = load_config(args.config)
    results = Path(args.results or f"results/{results_name(cfg)}")
    report = main(cfg, results, args.segment, args.controller, args.endpoint, args.pace, args.out, args.bundle)
    print(json.dumps(report, indent=2))
    return 0


def main(cfg, results, segment, controller, endpoint, pace="ts", out=None, bundle=None) -> dict:
    """The report; ``bundle``: the served bundle, whose fixed actuator centre (if it states one) the expected
    commands use: the simulation centres each segment on its own mean, which a causal service cannot know."""
    import logging

    from ..deploy.replay import bundle_centre, replay, simulated_commands
    from ..io import write_json

    cfg = load_config(cfg)
    centre = None if bundle is None else bundle_centre(bundle)
    act = cfg.get("actuator") or {}
    if centre is None and bundle is None and act.get("enabled") and act.get("centre") == "mean":
        logging.getLogger(__name__).warning(
            "replay: actuator.centre is mean: the expected commands centre the stroke on this segment's mean, a bundle "
            "on the training mean; pass --bundle to compare with the bundle's centre")
    xy, ts, expected = simulated_commands(cfg, results, segment, controller, actuator_centre=centre)
    report = replay(endpoint, xy, ts, expected, pace)
    report.pop("commands")
    report.pop("status")
    report.update(controller=controller, segment=str(segment))
    if out is not None:
        write_json(out, report)
    return report

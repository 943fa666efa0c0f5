"""Stage ``serve``: run one controller bundle as a real-time service over ZeroMQ.

Loads only the bundle (no results folder, no training code), binds ``--endpoint`` (REP socket;
``tcp://127.0.0.1:PORT`` or ``ipc://PATH``), answers each sensor frame with the mirror command
(binary frames: :mod:`predictive_pointing.deploy.frame`), and stops cleanly on SIGINT/SIGTERM,
writing the per-frame timings to ``--log``. See docs/bench.md.
"""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("serve", help="serve a controller bundle over ZeroMQ (one frame in, one command out)",
                       description=__doc__)
    p.add_argument("bundle", help="bundle folder (results/<name>/export/<controller>)")
    p.add_argument("--endpoint", default="tcp://127.0.0.1:5555", help="ZeroMQ endpoint to bind")
    p.add_argument("--engine", choices=["streaming", "onnx"], default="streaming",
                   help="Patch-MLP: the exact streaming predictor or the ONNX model per window")
    p.add_argument("--log", default=None, help="write per-frame latency and compute times here (.npz) at shutdown")
    p.add_argument("--allow-remote", action="store_true", help="allow a non-loopback tcp endpoint")
    p.add_argument("--spin", action="store_true",
                   help="busy-poll the socket between frames (a core of its own: no wake-up latency; 100 %% CPU)")
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    from ..deploy.service import serve

    stats = serve(args.bundle, args.endpoint, args.log, args.engine, args.allow_remote, spin=args.spin)
    print(json.dumps(stats))
    return 0

"""Stage ``export``: one controller bundle per configured controller (``results/<name>/export/<controller>/``).

Each bundle is ``manifest.json`` (validated by the package's JSON schema) plus the learned
models as ONNX, checked against torch with onnxruntime on real windows. See
:mod:`predictive_pointing.deploy.export` and docs/bench.md. Writes ``--out``/``export.json``
(bundles, skipped controllers and why, the ONNX check).
"""

from __future__ import annotations

from pathlib import Path

from ..config import add_config_argument, load_config, results_name


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="export every configured controller as a self-contained bundle", description=__doc__)
    add_config_argument(p)
    p.add_argument("--results", default=None, help="results folder (default: results/<data.name>)")
    p.add_argument("--out", default=None, help="output folder (default: <results>/export)")
    p.add_argument("--controllers", nargs="*", default=None, help="only these controllers")
    p.add_argument("--check-segment", default=None, help="segment whose windows check the ONNX export (default: first test)")
    p.add_argument("--check-windows", type=int, default=1000, help="windows of the ONNX check")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = load_config(args.config)
    results = Path(args.results or f"results/{results_name(cfg)}")
    out = main(cfg, results, args.out or results / "export", args.controllers, args.check_segment, args.check_windows)
    print(out)
    return 0


def main(cfg, results, out, controllers=None, check_segment=None, check_windows=1000) -> Path:
    from ..deploy.export import export_bundles
    from ..io import write_json

    cfg = load_config(cfg)
    summary = export_bundles(cfg, results, out, controllers, check_segment, check_windows)
    path = Path(out) / "export.json"
    write_json(path, summary)
    return path

"""Stage ``retrain``: the paper's retrain policy (``patchmlp_retrained``), CLI wrapper.

``--plan OUT.csv``: which model forecasts each test segment (previous minute's novel lines
vs the training minute of the model in force; :mod:`predictive_pointing.forecast.retrain`).
``--segment S --out F.pt``: fine-tune the trained Patch-MLP (``--models-dir``/patchmlp.pt)
on segment ``S``'s minute (config section ``retrain``).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser("retrain", help="the retrain policy: plan (which model when), or fine-tune on one minute",
                       description=__doc__)
    add_config_argument(p)
    p.add_argument("--index", required=True, help="segment index (results/<name>/data/index.csv)")
    p.add_argument("--plan", default=None, help="write the plan (CSV) to this path")
    p.add_argument("--models-dir", default=None, help="folder with patchmlp.pt (with --segment)")
    p.add_argument("--segment", default=None, help="segment whose minute the model is fine-tuned on")
    p.add_argument("--out", default=None, help="fine-tuned checkpoint (with --segment)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: model.threads)")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = load_config(args.config)
    if args.plan:
        print(plan_main(cfg, args.index, args.plan))
    else:
        print(fine_tune_main(cfg, args.index, args.models_dir, args.segment, args.out, args.threads))
    return 0


def plan_main(cfg: dict, index: str | Path, out: str | Path) -> Path:
    from ..data.segments import read_index
    from ..forecast.retrain import retrain_plan
    from ..io import write_csv

    cfg = load_config(cfg)
    plan = retrain_plan(read_index(index), cfg["diagnostics"])
    write_csv(out, plan)
    log.info("retrain plan: %d test segments, retrains after %s", len(plan),
             ", ".join(plan.loc[plan["trigger"], "model_from"]) or "none")
    return Path(out)


def fine_tune_main(cfg: dict, index: str | Path, models_dir: str | Path | None, segment: str | None,
                   out: str | Path | None, threads: int | None = None) -> Path:
    import json
    from ..data.segments import read_index, read_segment
    from ..errors import ConfigError, DataError
    from ..forecast.retrain import fine_tune
    from ..model.checkpoint import save_checkpoint

    cfg = load_config(cfg)
    if not (models_dir and segment and out):
        raise ConfigError("retrain: give --plan, or --models-dir, --segment and --out")
    idx = read_index(index)
    rows = idx[idx["segment_id"] == str(segment)]
    if rows.empty:
        raise DataError(f"{index}: no segment {segment!r}")
    seg = read_segment(rows.iloc[0]["path"], rows.iloc[0])
    rcfg = cfg["retrain"]
    result = fine_tune(Path(models_dir) / "patchmlp.pt", seg.xy, seg.ts, int(rcfg["epochs"]), float(rcfg["lr"]),
                       int(threads or cfg["model"]["threads"]))
    # plain JSON types only: the checkpoint is read back with torch.load(weights_only=True)
    history = json.loads(json.dumps(result.history, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    save_checkpoint(out, result.model, result.scaler, ts=seg.ts, extra={"fine_tuned_on": seg.segment_id,
                                                                        "history": history})
    log.info("fine-tuned on %s: best validation MSE %.3e -> %s", segment, result.history.get("best_val_loss", float("nan")), out)
    return Path(out)

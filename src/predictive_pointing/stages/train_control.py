"""Stage ``train-control``: control-aware learning on the training segment (DESIGN section 5).

``predictive-pointing train-control --config C --index data/index.csv --control-dir control
--models-dir models --model M`` with ``M`` one of

* ``feedforward_neural``: Patch-MLP command through the mirror model, warm-started from the
  linear FF with ``control_learning.warm_taps`` taps fitted on the training part
  -> ``models/feedforward_neural.pt`` + ``_history.json``;
* ``feedforward_neural_robust``: the same over mirrors drawn from ``control_learning.robust``
  -> ``models/feedforward_neural_robust.pt`` + ``_history.json``;
* ``feedforward_robust``: the linear FF fitted on the same drawn mirrors -> ``models/feedforward_robust.npz``;
* ``patchmlp_control``: ``models/patchmlp.pt`` fine-tuned on the PID's closed-loop residual
  (gains from ``control/pid.json``) -> ``models/patchmlp_control.pt`` + ``_history.json``;
* ``sensitivity``: every feedforward variant present in ``models/`` (plus the linear FF fitted on
  the training part, and ``feedforward_adaptive`` / ``feedforward_identified`` when in ``controllers``) against true mirrors off by ``control.feedforward.mismatch_pct`` and
  ``control_learning.robust.sensitivity_pct``, on the validation part -> ``--sensitivity-csv``
  (default ``models/feedforward_sensitivity.csv``) and a ``.json`` summary beside it.

Mirror, timing and PID gains come from the tune stage's ``pid.json`` (as the simulate stage reads them).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from .. import config as config_mod

log = logging.getLogger(__name__)

MODELS = ("feedforward_neural", "feedforward_neural_robust", "feedforward_robust", "patchmlp_control", "sensitivity")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "train-control", help="control-aware learning: neural / robust feedforward, control-aware forecaster",
        description=__doc__,
    )
    config_mod.add_config_argument(p)
    p.add_argument("--index", required=True, help="prepared segment index (data/index.csv)")
    p.add_argument("--control-dir", required=True, help="tune stage folder with pid.json (results/<name>/control)")
    p.add_argument("--models-dir", required=True, help="models folder: reads patchmlp.pt, writes the variant's files")
    p.add_argument("--model", choices=MODELS, required=True, help="which variant to train (or the sensitivity table)")
    p.add_argument("--sensitivity-csv", default=None, help="sensitivity table path (default MODELS_DIR/feedforward_sensitivity.csv)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: model.threads of the config)")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = config_mod.load_config(args.config)
    for path in main(cfg, args.index, args.control_dir, args.models_dir, args.model, threads=args.threads,
                     sensitivity_csv=args.sensitivity_csv):
        print(path)
    return 0


def train_settings(cfg: dict, variant: str):
    """``ControlTrainConfig`` of a variant: ``control_learning`` keys, ``forecaster`` overrides for patchmlp_control."""
    from ..model.control_train import ControlTrainConfig

    cl = cfg["control_learning"]
    keys = ("epochs", "lr", "lr_schedule", "chunk", "max_seconds", "seed")
    section = cl["forecaster"] if variant == "patchmlp_control" else cl["feedforward"]
    return ControlTrainConfig(**{k: section[k] if k in section else cl[k] for k in keys})


def main(cfg: dict, index, control_dir, models_dir, model: str, threads: int | None = None,
         sensitivity_csv=None) -> list[Path]:
    """Train ``model`` (see the module docstring) on the index's training segment; return the files written."""
    from ..control.registry import load_loop, read_pid_info
    from ..data.segments import read_index, train_segment
    from ..errors import ConfigError
    from .train import model_settings

    if model not in MODELS:
        raise ConfigError(f"--model must be one of {', '.join(MODELS)}, got {model!r}")
    cfg = config_mod.load_config(cfg)
    mcfg, _device, cfg_threads = model_settings(cfg)
    threads = int(threads or cfg_threads)
    seg = train_segment(read_index(index))
    loop = load_loop(control_dir, seg.ts, cfg)
    mirror = read_pid_info(Path(control_dir) / "pid.json")["mirror"]  # the mirror model the tune stage used
    fz = (float(mirror["f_hz"]), float(mirror["zeta"]))
    models_dir = Path(models_dir)
    prov = {"segment_id": seg.segment_id, "source": seg.source, "index": str(index), "n_samples": seg.n_samples,
            "ts": seg.ts, "units": seg.units, "control_dir": str(control_dir)}
    if model == "sensitivity":
        return _sensitivity(cfg, mcfg, seg, loop, fz, models_dir, sensitivity_csv)
    if model == "feedforward_robust":
        return _feedforward_robust(cfg, seg, loop, fz, models_dir, prov)
    if model == "patchmlp_control":
        return _patchmlp_control(cfg, seg, loop, models_dir, prov, threads)
    return _feedforward_neural(cfg, mcfg, seg, loop, fz, models_dir, prov, threads, robust=model.endswith("_robust"))


def drawn_mirrors(cfg: dict, f_hz: float, zeta: float, ts: float) -> tuple[list, list]:
    """The robust variants' mirrors: ``(params [(f, zeta)], TFs)`` from ``control_learning.robust``."""
    from ..control.mirror import mirror_tf
    from ..control.robust_feedforward import draw_mirrors

    rob = cfg["control_learning"]["robust"]
    params = draw_mirrors(f_hz, zeta, float(rob["spread_pct"]), int(rob["n_draws"]), int(rob["seed"]))
    return params, [mirror_tf(f, z, ts) for f, z in params]


def _feedforward_neural(cfg, mcfg, seg, loop, fz, models_dir: Path, prov, threads, robust: bool) -> list[Path]:
    from ..control.neural_feedforward import NeuralFeedforwardModel
    from ..io import write_json
    from ..model.control_train import train_feedforward_neural

    name = "feedforward_neural_robust" if robust else "feedforward_neural"
    ff_cfg = cfg["control"]["feedforward"]
    f_hz, zeta = fz
    L = loop.timing.latency_samples
    draws = None
    mirrors = loop.mirror_model
    if robust:
        draws, mirrors = drawn_mirrors(cfg, f_hz, zeta, seg.ts)
    res, fir = train_feedforward_neural(
        seg.xy, seg.ts, mcfg, mirrors, L, train_settings(cfg, name), taps=int(cfg["control_learning"]["warm_taps"]),
        ridge=float(ff_cfg["ridge"]), response_tol=float(cfg["control_learning"]["response_tol"]), name=name,
        threads=threads, provenance=prov,
    )
    h = res.history
    h.update(mirror={"f_hz": f_hz, "zeta": zeta}, drawn_mirrors=draws)
    net = NeuralFeedforwardModel(res.model, res.scaler, L, fir.h, seg.ts)
    path, hpath = models_dir / f"{name}.pt", models_dir / f"{name}_history.json"
    net.save(path, extra={"best_epoch": h["best_epoch"], "best_val_loss": h["best_val_loss"], "provenance": prov,
                          "git_revision": h["git_revision"], "mirror": h["mirror"]})
    write_json(hpath, h)
    log.info("%s: best epoch %d, validation residual power x/y %.4g/%.4g (linear warm start %.4g/%.4g), %.1f s -> %s",
             name, h["best_epoch"], *h["best_val_power"], *h["init_val_power"], h["total_seconds"], path)
    return [path, hpath]


def _feedforward_robust(cfg, seg, loop, fz, models_dir: Path, prov) -> list[Path]:
    from ..control.robust_feedforward import fit_robust_feedforward
    from ..io import write_json

    ff_cfg = cfg["control"]["feedforward"]
    f_hz, zeta = fz
    t0 = time.perf_counter()
    draws, mirrors = drawn_mirrors(cfg, f_hz, zeta, seg.ts)
    ff = fit_robust_feedforward(seg.xy, mirrors, loop.timing.latency_samples, int(ff_cfg["taps"]), float(ff_cfg["ridge"]))
    ff.f_hz, ff.zeta = f_hz, zeta
    path, hpath = models_dir / "feedforward_robust.npz", models_dir / "feedforward_robust_history.json"
    ff.save(path)
    write_json(hpath, {"drawn_mirrors": draws, "L": ff.L, "taps": ff.taps, "ridge": ff.ridge,
                       "total_seconds": time.perf_counter() - t0, "provenance": prov})
    log.info("feedforward_robust: %d drawn mirrors, %.1f s -> %s", len(mirrors), time.perf_counter() - t0, path)
    return [path, hpath]


def _patchmlp_control(cfg, seg, loop, models_dir: Path, prov, threads) -> list[Path]:
    from ..io import write_json
    from ..model.checkpoint import load_checkpoint, save_checkpoint
    from ..model.control_train import train_control_forecaster

    src = models_dir / "patchmlp.pt"
    model, scaler, meta = load_checkpoint(src)
    T = loop.servo.closed_loop()[0] if loop.mirror_model is loop.mirror else _model_servo(loop).closed_loop()[0]
    res = train_control_forecaster(
        seg.xy, seg.ts, model, scaler, T, loop.timing.horizon, loop.timing.lead,
        train_settings(cfg, "patchmlp_control"), response_tol=float(cfg["control_learning"]["response_tol"]),
        threads=threads, provenance={**prov, "warm_start": str(src)},
    )
    h = res.history
    h["gains"] = loop.gains.to_dict()
    path, hpath = models_dir / "patchmlp_control.pt", models_dir / "patchmlp_control_history.json"
    save_checkpoint(path, res.model, res.scaler, seg.ts, extra={
        "best_epoch": h["best_epoch"], "best_val_loss": h["best_val_loss"], "provenance": prov,
        "git_revision": h["git_revision"], "warm_start": str(src), "gains": h["gains"]})
    write_json(hpath, h)
    log.info("patchmlp_control: best epoch %d, validation closed-loop residual power x/y %.4g/%.4g "
             "(Patch-MLP PID %.4g/%.4g), %.1f s -> %s", h["best_epoch"], *h["best_val_power"], *h["init_val_power"],
             h["total_seconds"], path)
    return [path, hpath]


def _model_servo(loop):
    from ..control.closed_loop import ServoLoop
    from ..control.pid import pid_tf

    return ServoLoop(loop.mirror_model, pid_tf(loop.gains, loop.ts))


def _sensitivity(cfg, mcfg, seg, loop, fz, models_dir: Path, out) -> list[Path]:
    import numpy as np

    from ..control.feedforward import fit_feedforward
    from ..control.mirror_id import adaptive_sensitivity_commands
    from ..control.neural_feedforward import NeuralFeedforwardModel
    from ..control.robust_feedforward import (
        HALF_LOSS_ERROR_PCT, fit_robust_feedforward, half_loss_check, sensitivity_table,
    )
    from ..io import write_csv, write_json
    from ..model.mirror_loss import impulse_response

    cl = cfg["control_learning"]
    ff_cfg = cfg["control"]["feedforward"]
    f_hz, zeta = fz
    xy, L = seg.xy, loop.timing.latency_samples
    split = int(round(xy.shape[1] * (1.0 - mcfg.val_fraction)))
    taps, ridge = int(ff_cfg["taps"]), float(ff_cfg["ridge"])
    # linear variants refitted on the training part (the neural ones were trained on it)
    fir = fit_feedforward(xy[:, :split], loop.mirror_model, L, taps, ridge)
    commands = {"feedforward": fir.command(xy)}
    _, mirrors = drawn_mirrors(cfg, f_hz, zeta, seg.ts)
    if (models_dir / "feedforward_robust.npz").is_file():  # the variant is configured: same fit on the training part
        commands["feedforward_robust"] = fit_robust_feedforward(xy[:, :split], mirrors, L, taps, ridge).command(xy)
    for name in ("feedforward_neural", "feedforward_neural_robust"):
        if (models_dir / f"{name}.pt").is_file():
            commands[name] = NeuralFeedforwardModel.load(models_dir / f"{name}.pt", method=cl["inference"]).command(xy)
    commands.update(adaptive_sensitivity_commands(cfg, fir, xy, loop, f_hz, zeta, segment_id=seg.segment_id))
    history = impulse_response(loop.mirror, float(cl["response_tol"])).length
    valid_from = split + mcfg.window - 1 + L + history  # every window and the mirror's memory inside validation
    pcts = sorted(set(float(p) for p in ff_cfg["mismatch_pct"]) | set(float(p) for p in cl["robust"]["sensitivity_pct"]))
    table = sensitivity_table(commands, xy, f_hz, zeta, seg.ts, pcts, valid_from=valid_from,
                              in_range_pct=float(cl["robust"]["spread_pct"]))
    pairs = {r: n for r, n in (("feedforward_robust", "feedforward"),
                                ("feedforward_neural_robust", "feedforward_neural"),
                                ("feedforward_identified", "feedforward_adaptive")) if r in commands and n in commands}
    summary = {"half_loss_check": half_loss_check(table, pairs, HALF_LOSS_ERROR_PCT), "valid_from": int(valid_from),
               "n_samples": int(xy.shape[1] - valid_from), "variants": list(commands), "convention":
               "each variant trained once with the model mirror; true mirror = model * (1 + error)"}
    out = Path(out) if out else models_dir / "feedforward_sensitivity.csv"
    write_csv(out, table)
    write_json(out.with_suffix(".json"), summary)
    for key, v in summary["half_loss_check"].items():
        log.info("sensitivity %s: robust loses %.2f %%, nominal %.2f %% (ratio %.2f)", key, v["robust_loss_pct"],
                 v["nominal_loss_pct"], v["ratio"])
    return [out, out.with_suffix(".json")]

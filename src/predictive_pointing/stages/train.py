"""Stage ``train``: fit the Patch-MLP (or the linear predictor) on the training segment.

``predictive-pointing train --config C --index data/index.csv --models-dir DIR --model patchmlp``
writes ``DIR/patchmlp.pt``, ``DIR/patchmlp_history.json`` and ``DIR/loss_curve.png/.pdf``;
``--model linear`` writes ``DIR/linear.npz`` and ``DIR/linear_history.json``;
``--model all`` does both.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

from .. import config as config_mod

log = logging.getLogger(__name__)

MODELS = ("patchmlp", "linear", "all")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "train", help="train the Patch-MLP or the linear predictor on the training segment",
        description="Train a forecaster on the single training segment of a prepared dataset.",
    )
    config_mod.add_config_argument(p)
    p.add_argument("--index", required=True, help="prepared segment index (data/index.csv)")
    p.add_argument("--models-dir", required=True, help="output folder for the model files")
    p.add_argument("--model", choices=MODELS, default="patchmlp", help="which forecaster to train (default patchmlp)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: model.threads of the config)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = config_mod.load_config(args.config)
    main(cfg, args.index, args.models_dir, model=args.model, threads=args.threads, progress=not args.no_progress)
    return 0


def model_settings(cfg: dict):
    """``(PatchMLPConfig, device, threads)`` from the ``model`` section of a validated config."""
    from ..model.patch_mlp import PatchMLPConfig

    section = dict(cfg["model"])
    device = str(section.pop("device"))
    threads = int(section.pop("threads"))
    return PatchMLPConfig.from_dict(section), device, threads


def main(
    cfg: dict,
    index: str | os.PathLike,
    models_dir: str | os.PathLike,
    model: str = "patchmlp",
    threads: int | None = None,
    progress: bool = True,
) -> list[Path]:
    """Train ``model`` on the index's training segment; return the files written.

    ``cfg``: anything :func:`config.load_config` takes (it is validated and completed here).
    """
    from ..data.segments import read_index, train_segment
    from ..errors import ConfigError

    if model not in MODELS:
        raise ConfigError(f"--model must be one of {', '.join(MODELS)}, got {model!r}")
    cfg = config_mod.load_config(cfg)
    mcfg, device, cfg_threads = model_settings(cfg)
    threads = int(threads or cfg_threads)
    seg = train_segment(read_index(index))
    models_dir = Path(models_dir)
    provenance = {
        "segment_id": seg.segment_id, "source": seg.source, "provenance": seg.provenance,
        "index": str(index), "n_samples": seg.n_samples, "ts": seg.ts, "units": seg.units,
    }
    written: list[Path] = []
    if model in ("linear", "all"):
        written += _train_linear(cfg, mcfg, seg, models_dir, provenance)
    if model in ("patchmlp", "all"):
        written += _train_patchmlp(mcfg, device, threads, seg, models_dir, provenance, progress)
    return written


def _train_linear(cfg, mcfg, seg, models_dir: Path, provenance: dict) -> list[Path]:
    from ..forecast.linear import LinearForecaster
    from ..io import write_json

    lin = cfg["linear"]
    t0 = time.perf_counter()
    f = LinearForecaster(
        mcfg.horizon, orders=lin["orders"], ridge=float(lin["ridge"]),
        window=mcfg.window, val_fraction=mcfg.val_fraction,
    ).fit(seg.xy, seg.ts)
    path = models_dir / "linear.npz"
    f.save(path)
    hist = {
        "orders": list(f.orders), "val_mse": f.val_mse.tolist(), "order": f.order, "ridge": f.ridge,
        "horizon": f.horizon, "window": f.window, "val_fraction": f.val_fraction,
        "n_train": f.n_train, "n_val": f.n_val, "total_seconds": time.perf_counter() - t0,
        "provenance": provenance,
    }
    hpath = models_dir / "linear_history.json"
    write_json(hpath, hist)
    log.info("linear predictor: order %d, validation MSE %.4e -> %s", f.order, float(f.val_mse.min()), path)
    return [path, hpath]


def _train_patchmlp(mcfg, device, threads, seg, models_dir: Path, provenance: dict, progress: bool) -> list[Path]:
    from ..figures.training import plot_loss_curve
    from ..io import write_json
    from ..model.checkpoint import save_checkpoint
    from ..model.train import train_patchmlp

    res = train_patchmlp(seg.xy, seg.ts, mcfg, threads=threads, device=device, progress=progress, provenance=provenance)
    h = res.history
    path = models_dir / "patchmlp.pt"
    save_checkpoint(path, res.model, res.scaler, seg.ts, extra={
        "best_epoch": h["best_epoch"], "best_val_loss": h["best_val_loss"], "provenance": provenance,
        "git_revision": h["git_revision"], "init": h["init"], "init_val_loss": h["init_val_loss"],
    })
    hpath = models_dir / "patchmlp_history.json"
    write_json(hpath, h)
    figs = plot_loss_curve(h, models_dir / "loss_curve", synthetic=seg.source == "synthetic")
    log.info("patchmlp: best epoch %d (0: the %s init), validation MSE %.4e (init %.4e), %.1f s -> %s",
             h["best_epoch"], h["init"], h["best_val_loss"], h["init_val_loss"], h["total_seconds"], path)
    return [path, hpath, *figs]

"""Saving and loading a trained Patch-MLP with its scaler, sample period and config.

The checkpoint is a plain dict (see docs/ARCHITECTURE.md) readable with
``torch.load(weights_only=True)``, so loading never executes pickled code.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from ..errors import CheckpointError
from ..io import atomic_path
from .patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig

FORMAT = "predictive-pointing/patchmlp"
VERSION = 1
_CORE = ("format", "version", "config", "scaler", "ts", "state_dict")


def save_checkpoint(
    path: str | os.PathLike,
    model: PatchMLP,
    scaler: MinMaxScaler,
    ts: float,
    extra: dict | None = None,
) -> Path:
    """Write model + scaler + ts atomically to ``path``; ``extra`` keys are stored beside them."""
    extra = dict(extra or {})
    clash = sorted(set(extra) & set(_CORE))
    if clash:
        raise ValueError(f"extra checkpoint keys clash with reserved keys: {', '.join(clash)}")
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    obj = {
        "format": FORMAT,
        "version": VERSION,
        "config": model.cfg.to_dict(),
        "scaler": scaler.to_dict(),
        "ts": float(ts),
        "state_dict": state,
        **extra,
    }
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
    return path


def load_checkpoint(path: str | os.PathLike) -> tuple[PatchMLP, MinMaxScaler, dict]:
    """Read a checkpoint; return ``(model in eval mode, scaler, meta)``.

    ``meta`` holds ``ts``, ``config``, ``version`` and every extra key. Any problem
    raises :class:`CheckpointError` naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found (run the train stage first)")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupted, truncated or not a torch file at all
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: unreadable or corrupted checkpoint ({msg[:200]})") from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a predictive-pointing Patch-MLP checkpoint (format != {FORMAT!r})")
    if obj.get("version") != VERSION:
        raise CheckpointError(f"{path}: unknown checkpoint version {obj.get('version')!r}, expected {VERSION}")
    missing = [k for k in _CORE if k not in obj]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks key(s) {', '.join(missing)}")
    try:
        cfg = PatchMLPConfig.from_dict(dict(obj["config"]))
        scaler = MinMaxScaler.from_dict(obj["scaler"])
        model = PatchMLP(cfg)
        model.load_state_dict(obj["state_dict"], strict=True)
    except Exception as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: state dict or scaler does not match the stored config ({msg[:200]})") from None
    model.eval()
    meta = {k: v for k, v in obj.items() if k not in ("state_dict", "scaler", "format")}
    meta["ts"] = float(obj["ts"])
    return model, scaler, meta

"""Names -> forecasters: loading the trained ones, and the validation MSE table."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..config import schema_default
from ..errors import ConfigError
from .base import Forecaster

#: every predictor name a config may list (the oracle is always added by the stages)
PREDICTORS = ("persistence", "linear", "patchmlp", "patchmlp_retrained", "oracle")

MODEL_FILES = {"linear": "linear.npz", "patchmlp": "patchmlp.pt"}


def _horizon(cfg: dict) -> int:
    try:
        return int(cfg["model"]["horizon"])
    except (KeyError, TypeError):
        raise ConfigError("config: key model.horizon is required to build a forecaster") from None


def load_forecaster(name: str, cfg: dict, models_dir: str | os.PathLike, method: str = "fast",
                    device: str = schema_default("model.device"), segment_id: str | None = None) -> Forecaster:
    """The forecaster ``name``: persistence/oracle from the config, linear/patchmlp from ``models_dir``.

    ``device`` (the config's ``model.device``) is where the Patch-MLP runs.
    ``patchmlp_retrained`` is the Patch-MLP that the retrain plan (``models/retrained/plan.csv``)
    puts in force for ``segment_id``; on the training segment (validation) the original one.
    """
    horizon = _horizon(cfg)
    models_dir = Path(models_dir)
    if name == "persistence":
        from .persistence import PersistenceForecaster

        return PersistenceForecaster(horizon)
    if name == "oracle":
        from .oracle import OracleForecaster

        return OracleForecaster(horizon)
    if name == "linear":
        from .linear import LinearForecaster

        f = LinearForecaster.load(models_dir / MODEL_FILES["linear"])
        if f.horizon != horizon:
            raise ConfigError(f"{models_dir / MODEL_FILES['linear']}: fitted for horizon {f.horizon}, config model.horizon is {horizon}")
        return f
    if name == "patchmlp":
        from .patchmlp_forecaster import PatchMLPForecaster

        return PatchMLPForecaster.from_checkpoint(models_dir / MODEL_FILES["patchmlp"], method=method, horizon=horizon,
                                                  device=device)
    if name == "patchmlp_retrained":
        from .patchmlp_forecaster import PatchMLPForecaster
        from .retrain import PLAN_FILE, model_for, read_plan

        path = models_dir / MODEL_FILES["patchmlp"]
        if segment_id is not None:
            plan = read_plan(models_dir / "retrained" / PLAN_FILE)
            if str(segment_id) in set(plan["segment_id"]):
                path = model_for(plan, segment_id, models_dir)
        f = PatchMLPForecaster.from_checkpoint(path, method=method, horizon=horizon, device=device)
        f.name = name
        return f
    raise ConfigError(f"predictors: unknown predictor {name!r}, expected one of {', '.join(PREDICTORS)}")


def validation_table(train_xy: np.ndarray, ts: float, forecasters, val_fraction: float) -> pd.DataFrame:
    """MSE of each forecaster on the validation part of the training segment.

    Evaluated samples: ``k >= split + max(warmup)``, so that every predictor's whole input
    window (``k - warmup .. k - horizon``) lies inside the validation part; with the
    Patch-MLP present these are exactly its validation targets. ``mse_scaled`` is in the
    training segment's min-max units, averaged over both axes (as the training loss);
    the paper's per-sample squared norm is twice that. ``mse_x``/``mse_y`` are in
    physical units squared. ``forecasters``: a dict name -> Forecaster or a list.
    """
    from ..model.patch_mlp import MinMaxScaler

    items = list(forecasters.items()) if isinstance(forecasters, dict) else [(f.name, f) for f in forecasters]
    xy = np.asarray(train_xy, dtype=np.float64)
    n = xy.shape[1]
    split = int(round(n * (1.0 - val_fraction)))
    first = split + max(f.warmup for _, f in items)
    if first >= n:
        raise ConfigError(f"validation part ({n - split} samples) is shorter than the longest warm-up")
    scaler = MinMaxScaler.fit(xy)
    span = (scaler.hi - scaler.lo)[:, None]
    rows = []
    for name, f in items:
        err = f.predict(xy)[:, first:] - xy[:, first:]  # (2, n - first)
        if not np.all(np.isfinite(err)):
            raise ConfigError(f"predictor {name!r} has no forecast for some validation samples")
        rows.append(
            {
                "predictor": name,
                "mse_scaled": float(np.mean((err / span) ** 2)),
                "mse_x": float(np.mean(err[0] ** 2)),
                "mse_y": float(np.mean(err[1] ** 2)),
                "n_samples": int(err.shape[1]),
            }
        )
    return pd.DataFrame(rows, columns=["predictor", "mse_scaled", "mse_x", "mse_y", "n_samples"])

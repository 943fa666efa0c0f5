"""Persistence: the forecast of ``d[k]`` is the last available sample ``d[k - horizon]``."""

from __future__ import annotations

import numpy as np

from .base import Forecaster


class PersistenceForecaster(Forecaster):
    """``f[k] = xy[k - horizon]``; the naive baseline, nothing to fit."""

    name = "persistence"

    @property
    def warmup(self) -> int:
        return self.horizon

    def fit(self, train_xy: np.ndarray, ts: float) -> "PersistenceForecaster":
        return self

    def predict(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        out = np.full_like(xy, np.nan)
        h = self.horizon
        if xy.shape[1] > h:
            out[:, h:] = xy[:, :-h]
        return out

"""Oracle: the true future, ``f[k] = xy[k]``; the upper bound of any forecaster.

It deliberately breaks the no-look-ahead contract of :class:`Forecaster` (that is its
point); the controllers use it only as the reference limit.
"""

from __future__ import annotations

import numpy as np

from .base import Forecaster


class OracleForecaster(Forecaster):
    """``f[k] = xy[k]``: a perfect forecaster (no warm-up)."""

    name = "oracle"

    @property
    def warmup(self) -> int:
        return 0

    def fit(self, train_xy: np.ndarray, ts: float) -> "OracleForecaster":
        return self

    def predict(self, xy: np.ndarray) -> np.ndarray:
        return np.array(xy, dtype=np.float64, copy=True)

"""The one interface every predictor implements; controllers and metrics see only this.

Contract of :meth:`Forecaster.predict`: for a series ``xy`` of shape ``(2, n)`` it returns
``f`` of the same shape where ``f[:, k]`` is the forecast of ``xy[:, k]`` made only from
``xy[:, :k - horizon + 1]`` (data that ends at sample ``k - horizon``), and NaN where the
predictor has no full window yet. Values are in physical units (not scaled).
"""

from __future__ import annotations

import abc
import os

import numpy as np


class Forecaster(abc.ABC):
    """Fit on the training segment, then forecast whole series ``horizon`` samples ahead."""

    #: short name used in tables, file keys and figures (e.g. "patchmlp", "linear")
    name: str = "forecaster"

    def __init__(self, horizon: int):
        self.horizon = int(horizon)

    @property
    @abc.abstractmethod
    def warmup(self) -> int:
        """Number of leading samples for which :meth:`predict` returns NaN."""

    @abc.abstractmethod
    def fit(self, train_xy: np.ndarray, ts: float) -> "Forecaster":
        """Fit on the training segment ``(2, n)``; return self."""

    @abc.abstractmethod
    def predict(self, xy: np.ndarray) -> np.ndarray:
        """Forecast every sample of ``xy (2, n)``; see the module docstring."""

    def save(self, path: str | os.PathLike) -> None:  # pragma: no cover - overridden where state exists
        raise NotImplementedError(f"{type(self).__name__} has no saved state")

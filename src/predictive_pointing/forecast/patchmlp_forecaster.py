"""The Patch-MLP behind the :class:`Forecaster` interface.

``predict`` scales with the training min/max, runs every full window (plain batch path
or the FFT overlap-save path of ``model/fast_infer.py``), inverse-scales, and places the
output of the window starting at ``j`` at sample ``j + N - 1 + horizon``. Samples before
``warmup = N - 1 + horizon`` are NaN; windows whose target would fall past the end are
not computed.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import ConfigError
from .base import Forecaster

METHODS = ("plain", "fast")


class PatchMLPForecaster(Forecaster):
    """Forecasts with a trained :class:`PatchMLP` and its :class:`MinMaxScaler`."""

    name = "patchmlp"

    def __init__(self, model, scaler, horizon: int | None = None, method: str = "plain", ts: float = float("nan")):
        cfg = model.cfg
        super().__init__(cfg.horizon if horizon is None else horizon)
        if self.horizon != cfg.horizon:
            raise ConfigError(f"model.horizon is {self.horizon} but the Patch-MLP was trained for horizon {cfg.horizon}")
        if method not in METHODS:
            raise ConfigError(f"inference method must be 'plain' or 'fast', got {method!r}")
        self.model, self.scaler, self.method, self.ts = model.eval(), scaler, method, float(ts)
        self.history: dict | None = None

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike, method: str = "plain", horizon: int | None = None,
                        device: str = "cpu") -> "PatchMLPForecaster":
        """Load ``path`` (see :func:`model.checkpoint.load_checkpoint`) onto ``device``
        (``model.device``: auto | cpu | cuda, see :func:`model.device.resolve_device`)."""
        from ..model.checkpoint import load_checkpoint
        from ..model.device import resolve_device

        model, scaler, meta = load_checkpoint(path)
        model = model.to(resolve_device(device))
        if horizon is not None and int(horizon) != model.cfg.horizon:
            raise ConfigError(f"{path}: checkpoint horizon {model.cfg.horizon} differs from model.horizon {horizon}")
        return cls(model, scaler, method=method, ts=meta["ts"])

    @property
    def warmup(self) -> int:
        return self.model.cfg.window - 1 + self.horizon

    def fit(self, train_xy: np.ndarray, ts: float, **train_kwargs) -> "PatchMLPForecaster":
        """Retrain with the model's config (see :func:`model.train.train_patchmlp`)."""
        from ..model.train import train_patchmlp

        res = train_patchmlp(train_xy, ts, self.model.cfg, **train_kwargs)
        self.model, self.scaler, self.history, self.ts = res.model, res.scaler, res.history, float(ts)
        self._fast = None  # the filter spectra of the old weights
        return self

    def save(self, path: str | os.PathLike) -> None:
        from ..model.checkpoint import save_checkpoint

        save_checkpoint(path, self.model, self.scaler, self.ts)

    def predict_scaled_windows(self, scaled: np.ndarray) -> np.ndarray:
        """Scaled output ``(2, n - N + 1)`` for every full window of ``scaled (2, n)``."""
        scaled = np.ascontiguousarray(scaled, dtype=np.float32)
        if self.method == "fast":
            try:
                from ..model.fast_infer import predict_windows_fast
            except ImportError as exc:
                raise ConfigError(f"inference method 'fast' is unavailable ({exc}); use method 'plain'") from None
            return self._fast_predictor(scaled.shape[-1])(scaled)
        from ..model.infer import predict_windows_plain

        return predict_windows_plain(self.model, scaled)

    def _fast_predictor(self, n: int):
        """The FFT predictor for series of ``n`` samples, kept while the model is the same one
        (its filter spectra cost ~0.2 s CPU; a batch forecasts many minutes with one model)."""
        from ..model.fast_infer import FastBatchPredictor, block_nfft

        key = (id(self.model), block_nfft(self.model.cfg.window, None, n))
        cached = getattr(self, "_fast", None)
        if cached is None or cached[0] != key:
            cached = (key, FastBatchPredictor(self.model, max_length=n))
            self._fast = cached
        return cached[1]

    def predict(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        n = xy.shape[1]
        out = np.full((2, n), np.nan)
        w = self.warmup
        if n <= w:
            return out
        # windows that end at or before n - 1 - horizon: the last horizon samples are never inputs
        scaled = self.scaler.transform(xy[:, : n - self.horizon])
        cols = np.asarray(self.predict_scaled_windows(scaled), dtype=np.float64)  # (2, n - w)
        out[:, w:] = self.scaler.inverse(cols)
        return out

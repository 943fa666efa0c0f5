"""The classical least-squares (Wiener) linear predictor on the Patch-MLP's window.

Each axis at ``k`` is predicted from the last ``p`` samples of both axes ending at
``k - horizon`` plus a constant, in the same min-max units as the Patch-MLP. It is fitted
on the same training windows (targets ``k`` whose ``N``-sample window and target lie
before the split) and ``p`` is chosen among ``orders`` (those ``<= window``) by MSE on the
same validation targets (``k >= split + N - 1 + horizon``). The coefficients stay the
ones fitted on the training part (as the Patch-MLP's weights do).

Coefficient layout, ``coef`` of shape ``(1 + 2p, 2)``: row 0 is the constant, row
``1 + 2l + c`` multiplies axis ``c`` at lag ``l`` (sample ``k - horizon - l``); column
= predicted axis.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import schema_default
from ..errors import CheckpointError, ConfigError, DataError
from ..io import write_npz
from ..model.patch_mlp import MinMaxScaler
from .base import Forecaster

_BLOCK = 8192  # design-matrix rows per block (bounded memory)


class LinearForecaster(Forecaster):
    """Ridge-regularised least-squares predictor, order chosen by validation MSE."""

    name = "linear"

    def __init__(
        self,
        horizon: int,
        orders=tuple(schema_default("linear.orders")),
        ridge: float = schema_default("linear.ridge"),
        window: int = schema_default("model.window"),
        val_fraction: float = schema_default("model.val_fraction"),
    ):
        super().__init__(horizon)
        if self.horizon < 1:
            raise ConfigError(f"linear: horizon must be >= 1, got {horizon}")
        self.window = int(window)
        self.orders = tuple(sorted({int(p) for p in orders if 1 <= int(p) <= self.window}))
        if not self.orders:
            raise ConfigError(f"linear.orders {list(orders)}: need at least one order in 1..{self.window} (the model window)")
        if ridge < 0:
            raise ConfigError(f"linear.ridge must be >= 0, got {ridge}")
        self.ridge = float(ridge)
        self.val_fraction = float(val_fraction)
        self.coef: np.ndarray | None = None
        self.order: int | None = None
        self.scaler: MinMaxScaler | None = None
        self.val_mse: np.ndarray | None = None  # per order, scaled units (mean over axes)
        self.n_train = self.n_val = 0

    # -- state -------------------------------------------------------------------------
    @property
    def warmup(self) -> int:
        self._check_fitted()
        return self.order - 1 + self.horizon

    def _check_fitted(self):
        if self.coef is None:
            raise RuntimeError("LinearForecaster is not fitted (call fit or load)")

    # -- fitting -----------------------------------------------------------------------
    def _design(self, z: np.ndarray, ks: np.ndarray, p: int) -> np.ndarray:
        """Regressors ``(len(ks), 1 + 2p)`` for targets ``ks`` of ``z (2, n)``."""
        idx = ks[:, None] - self.horizon - np.arange(p)  # (B, p): sample of lag l
        lags = z[:, idx].transpose(1, 2, 0).reshape(len(ks), 2 * p)  # (2, B, p) -> (B, p, 2) -> (B, 2p)
        return np.hstack([np.ones((len(ks), 1)), lags])

    def fit(self, train_xy: np.ndarray, ts: float = float("nan")) -> "LinearForecaster":
        """Fit every candidate order on the training targets, keep the best on validation."""
        xy = np.asarray(train_xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[0] != 2 or not np.all(np.isfinite(xy)):
            raise DataError(f"linear: training series must be finite with shape (2, n), got {xy.shape}")
        n = xy.shape[1]
        split = int(round(n * (1.0 - self.val_fraction)))
        first = self.window - 1 + self.horizon  # first target with a full model window
        train_k = np.arange(first, split)
        val_k = np.arange(split + first, n)
        if len(train_k) < 1 or len(val_k) < 1:
            raise DataError(f"linear: {n} samples too short for window {self.window} + horizon {self.horizon} on both sides of the split")
        self.scaler = MinMaxScaler.fit(xy)
        z = self.scaler.transform(xy)
        pmax = max(self.orders)
        dim = 1 + 2 * pmax
        gram, cross = np.zeros((dim, dim)), np.zeros((dim, 2))
        for b in range(0, len(train_k), _BLOCK):
            ks = train_k[b : b + _BLOCK]
            phi = self._design(z, ks, pmax)  # (B, dim)
            gram += phi.T @ phi
            cross += phi.T @ z[:, ks].T
        coefs = {p: self._solve(gram, cross, p) for p in self.orders}
        sse = np.zeros(len(self.orders))
        for b in range(0, len(val_k), _BLOCK):
            ks = val_k[b : b + _BLOCK]
            phi = self._design(z, ks, pmax)
            target = z[:, ks].T  # (B, 2)
            for i, p in enumerate(self.orders):
                sse[i] += np.sum((phi[:, : 1 + 2 * p] @ coefs[p] - target) ** 2)
        self.val_mse = sse / (2 * len(val_k))
        best = int(np.argmin(self.val_mse))
        self.order = self.orders[best]
        self.coef = coefs[self.order]
        self.n_train, self.n_val = len(train_k), len(val_k)
        return self

    def _solve(self, gram: np.ndarray, cross: np.ndarray, p: int) -> np.ndarray:
        """Ridge solution for order ``p``; the penalty is ``ridge * trace/dim`` on the lag terms."""
        d = 1 + 2 * p
        a = gram[:d, :d].copy()
        lam = self.ridge * np.trace(a[1:, 1:]) / (2 * p)
        a[np.arange(1, d), np.arange(1, d)] += lam
        return np.linalg.solve(a, cross[:d])

    # -- forecasting -------------------------------------------------------------------
    def predict(self, xy: np.ndarray) -> np.ndarray:
        """``f[:, k]`` from ``xy[:, k-horizon-p+1 .. k-horizon]``; NaN for ``k < p - 1 + horizon``."""
        self._check_fitted()
        xy = np.asarray(xy, dtype=np.float64)
        n, p, h = xy.shape[1], self.order, self.horizon
        out = np.full((2, n), np.nan)
        if n <= p - 1 + h:
            return out
        z = self.scaler.transform(xy)
        pred = np.empty((2, n - (p - 1 + h)))
        for c in range(2):
            acc = np.full(pred.shape[1], self.coef[0, c])
            for ci in range(2):
                g = self.coef[1 + ci :: 2, c]  # (p,): tap l multiplies z[ci, i - l]
                acc += np.convolve(z[ci, : n - h], g, mode="full")[p - 1 : n - h]  # direct, causal
            pred[c] = acc
        out[:, p - 1 + h :] = self.scaler.inverse(pred)
        return out

    # -- persistence -------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write coefficients, chosen order and per-order validation MSE to ``.npz`` (atomic)."""
        self._check_fitted()
        write_npz(
            path,
            coef=self.coef,
            order=np.int64(self.order),
            orders=np.asarray(self.orders, dtype=np.int64),
            val_mse=self.val_mse,
            horizon=np.int64(self.horizon),
            ridge=np.float64(self.ridge),
            window=np.int64(self.window),
            val_fraction=np.float64(self.val_fraction),
            lo=self.scaler.lo,
            hi=self.scaler.hi,
            n_train=np.int64(self.n_train),
            n_val=np.int64(self.n_val),
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> "LinearForecaster":
        """Read a forecaster written by :meth:`save`."""
        path = Path(path)
        if not path.is_file():
            raise CheckpointError(f"{path}: linear predictor not found (run the train stage with --model linear)")
        try:
            with np.load(path, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
            f = cls(int(d["horizon"]), tuple(int(p) for p in d["orders"]), float(d["ridge"]),
                    int(d["window"]), float(d["val_fraction"]))
            f.coef = np.asarray(d["coef"], dtype=np.float64)
            f.order = int(d["order"])
            f.val_mse = np.asarray(d["val_mse"], dtype=np.float64)
            f.scaler = MinMaxScaler(d["lo"], d["hi"])
            f.n_train, f.n_val = int(d.get("n_train", 0)), int(d.get("n_val", 0))
        except Exception as exc:
            raise CheckpointError(f"{path}: not a linear predictor file ({type(exc).__name__}: {exc})") from None
        if f.coef.shape != (1 + 2 * f.order, 2):
            raise CheckpointError(f"{path}: coefficients of shape {f.coef.shape} do not match order {f.order}")
        return f

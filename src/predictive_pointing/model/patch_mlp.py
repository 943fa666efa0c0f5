"""The Patch-MLP of the paper (section "Patch MLP"), exactly as defined there.

Window of ``N`` samples of both axes -> ``M = N / P`` patches of ``P`` samples per axis,
each flattened to ``2P`` values (x part then y part) -> one shared ``Linear(2P, d)``
embedding -> concatenation to ``M d`` -> ``Linear(M d, 512)`` - ReLU - ``Linear(512, 128)``
- ReLU - ``Linear(128, 2)``. With the paper's sizes it has 2,739,330 parameters.

Inputs and outputs are min-max scaled values (see :class:`MinMaxScaler`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from ..errors import ConfigError


@dataclass
class PatchMLPConfig:
    """Hyper-parameters of the model and its training; travels inside every checkpoint."""

    window: int = 2000  # N: input samples per axis
    patch: int = 100  # P: samples per patch and axis; M = N / P patches
    d_model: int = 256  # d: patch embedding width
    hidden: tuple[int, ...] = (512, 128)  # widths of the ReLU layers after concatenation
    horizon: int = 5  # forecast d[k] from the window that ends at k - horizon
    channels: int = 2  # x and y
    epochs: int = 50
    batch_size: int = 256
    lr: float = 1e-3  # Adam learning rate
    lr_schedule: str = "cosine"  # "constant" or "cosine" (per-step cosine decay to 0 over all epochs)
    val_fraction: float = 0.2  # last 20 % of the training minute validates
    seed: int = 0
    trainer: str = "fast"  # "fast" (FFT chunks) or "plain" (reference)
    chunk: int = 1024  # fast trainer: contiguous windows per FFT chunk

    def __post_init__(self):
        self.hidden = tuple(int(h) for h in self.hidden)
        if self.window <= 0 or self.patch <= 0 or self.window % self.patch:
            raise ConfigError(
                f"model.window ({self.window}) must be a positive multiple of model.patch ({self.patch})"
            )
        if self.horizon < 1:
            raise ConfigError(f"model.horizon must be >= 1, got {self.horizon}")
        if not 0.0 < self.val_fraction < 1.0:
            raise ConfigError(f"model.val_fraction must be in (0, 1), got {self.val_fraction}")
        if self.lr_schedule not in ("constant", "cosine"):
            raise ConfigError(f"model.lr_schedule must be 'constant' or 'cosine', got {self.lr_schedule!r}")
        if self.trainer not in ("fast", "plain"):
            raise ConfigError(f"model.trainer must be 'fast' or 'plain', got {self.trainer!r}")

    @property
    def n_patches(self) -> int:
        return self.window // self.patch

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PatchMLPConfig":
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"unknown model config key(s): {', '.join(unknown)}")
        return cls(**d)


class PatchMLP(nn.Module):
    """Patch-MLP: ``(B, 2, N)`` scaled windows -> ``(B, 2)`` scaled forecasts."""

    def __init__(self, cfg: PatchMLPConfig | None = None, **overrides):
        super().__init__()
        if cfg is None:
            cfg = PatchMLPConfig(**overrides)
        elif overrides:
            cfg = PatchMLPConfig(**{**cfg.to_dict(), **overrides})
        self.cfg = cfg
        c, p, m, d = cfg.channels, cfg.patch, cfg.n_patches, cfg.d_model
        self.embed = nn.Linear(c * p, d)  # shared over patches
        layers: list[nn.Module] = []
        width = m * d
        for h in cfg.hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, c))
        self.mlp = nn.Sequential(*layers)

    def patches(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, C, N)`` -> ``(B, M, C*P)``: patch i is x[i*P:(i+1)*P] then y[...]."""
        b, c, n = x.shape
        cfg = self.cfg
        if c != cfg.channels or n != cfg.window:
            raise ValueError(f"PatchMLP expects input (B, {cfg.channels}, {cfg.window}), got {tuple(x.shape)}")
        return x.reshape(b, c, cfg.n_patches, cfg.patch).permute(0, 2, 1, 3).reshape(b, cfg.n_patches, c * cfg.patch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.embed(self.patches(x))  # (B, M, d)
        return self.mlp(z.flatten(1))  # (B, M*d) -> (B, C)

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


class MinMaxScaler:
    """Per-axis min-max scaling to [0, 1] with the training segment's min and max."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.lo = np.asarray(lo, dtype=np.float64).reshape(-1)
        self.hi = np.asarray(hi, dtype=np.float64).reshape(-1)
        span = self.hi - self.lo
        if np.any(~np.isfinite(span)) or np.any(span <= 0):
            raise ValueError(f"min-max scaler needs hi > lo on every axis, got lo={self.lo}, hi={self.hi}")

    @classmethod
    def fit(cls, xy: np.ndarray) -> "MinMaxScaler":
        """Fit on ``(C, n)`` data."""
        return cls(np.min(xy, axis=1), np.max(xy, axis=1))

    def transform(self, xy: np.ndarray) -> np.ndarray:
        return (xy - self.lo[:, None]) / (self.hi - self.lo)[:, None]

    def inverse(self, s: np.ndarray) -> np.ndarray:
        return s * (self.hi - self.lo)[:, None] + self.lo[:, None]

    def to_dict(self) -> dict:
        return {"lo": self.lo.tolist(), "hi": self.hi.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "MinMaxScaler":
        return cls(d["lo"], d["hi"])

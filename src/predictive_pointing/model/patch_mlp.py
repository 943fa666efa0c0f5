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

from ..config import schema_default
from ..errors import ConfigError


#: input channels: the x and the y axis (fixed by the data format, not a config key)
CHANNELS = 2


@dataclass
class PatchMLPConfig:
    """Hyper-parameters of the model and its training; travels inside every checkpoint.

    Every field but ``channels`` is the config key ``model.<field>`` and defaults to the
    schema's default (``workflow/schemas/config.schema.yaml``, documented in
    ``config/config.yaml``). The paper's own training (init random, 50 epochs, lr 1e-3)
    differs from those defaults in ``init`` and ``epochs``.
    """

    window: int = schema_default("model.window")  # N: input samples per axis
    patch: int = schema_default("model.patch")  # P: samples per patch and axis; M = N / P patches
    d_model: int = schema_default("model.d_model")  # d: patch embedding width
    hidden: tuple[int, ...] = tuple(schema_default("model.hidden"))  # widths of the ReLU layers after concatenation
    horizon: int = schema_default("model.horizon")  # forecast d[k] from the window that ends at k - horizon
    channels: int = CHANNELS  # x and y
    epochs: int = schema_default("model.epochs")
    batch_size: int = schema_default("model.batch_size")
    lr: float = schema_default("model.lr")  # Adam learning rate from a random init
    lr_schedule: str = schema_default("model.lr_schedule")  # "constant" or "cosine" (per-step cosine decay to 0 over all epochs)
    init: str = schema_default("model.init")  # "random" (PyTorch default, the paper) or "linear" (warm start, see init_linear_forecast)
    init_orders: tuple[int, ...] = tuple(schema_default("model.init_orders"))  # init linear: LS orders, best on validation
    init_ridge: float = schema_default("model.init_ridge")  # init linear: relative ridge of the LS fit (as linear.ridge)
    finetune_lr: float = schema_default("model.finetune_lr")  # Adam learning rate after the linear warm start
    val_fraction: float = schema_default("model.val_fraction")  # last part of the training minute validates
    seed: int = schema_default("model.seed")
    trainer: str = schema_default("model.trainer")  # "fast" (FFT chunks) or "plain" (reference)
    chunk: int = schema_default("model.chunk")  # fast trainer: contiguous windows per FFT chunk

    def __post_init__(self):
        self.hidden = tuple(int(h) for h in self.hidden)
        self.init_orders = tuple(int(p) for p in self.init_orders)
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
        if self.init not in ("random", "linear"):
            raise ConfigError(f"model.init must be 'random' or 'linear', got {self.init!r}")
        if not self.lr > 0 or not self.finetune_lr > 0:
            raise ConfigError(f"model.lr and model.finetune_lr must be > 0, got {self.lr} and {self.finetune_lr}")
        if self.trainer not in ("fast", "plain"):
            raise ConfigError(f"model.trainer must be 'fast' or 'plain', got {self.trainer!r}")

    @property
    def n_patches(self) -> int:
        return self.window // self.patch

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        d["init_orders"] = list(self.init_orders)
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


def init_linear_forecast(model: PatchMLP, taps: np.ndarray, bias: np.ndarray) -> None:
    """Set the weights so that the model computes a given linear forecast exactly.

    After this call ``model(x)[:, o] == sum_{c,n} taps[o, c, n] * x[:, c, n] + bias[o]`` (up
    to float rounding), for any input. Why: the front end (embedding + first Linear) is a
    linear FIR bank, so the paper's architecture contains every linear predictor on its
    window; starting from the least-squares one, training can only be judged against it.

    How: hidden units ``2o`` and ``2o+1`` of every layer carry ``+f_o`` and ``-f_o``
    (``ReLU(f) - ReLU(-f) = f`` through both ReLU layers), the output layer subtracts them.
    The embedding's first ``r`` rows become an orthonormal basis (at the default init's
    row norm) of the patches of ``taps`` (``r`` = their rank, at most ``d_model``); the
    other rows and every other unit keep their random init, and every weight from a
    non-carrier unit into a carrier or an output is zero, so they do not change the output
    now but learn from the first step on.

    Parameters
    ----------
    taps : array (C, C, N): output axis, input axis, window position (N-1 = the last sample)
    bias : array (C,)
    """
    cfg = model.cfg
    c, p, m, d = cfg.channels, cfg.patch, cfg.n_patches, cfg.d_model
    taps = np.asarray(taps, dtype=np.float64)
    bias = np.asarray(bias, dtype=np.float64).reshape(-1)
    if taps.shape != (c, c, cfg.window) or bias.shape != (c,):
        raise ValueError(f"linear forecast needs taps {(c, c, cfg.window)} and bias ({c},), got {taps.shape}, {bias.shape}")
    if min(cfg.hidden) < 2 * c:
        raise ConfigError(f"model.init linear needs every hidden width >= {2 * c}, got {list(cfg.hidden)}")
    # (C_out, M, C*P): patch i of output o's filter, laid out like PatchMLP.patches (x part then y part)
    t = taps.reshape(c, c, m, p).transpose(0, 2, 1, 3).reshape(c, m, c * p)
    flat = t.reshape(c * m, c * p)
    _, sv, vt = np.linalg.svd(flat, full_matrices=False)
    rank = int(np.sum(sv > sv[0] * 1e-10)) if sv.size and sv[0] > 0 else 0
    if rank > d:
        raise ConfigError(
            f"model.init linear: the linear filter's patches span {rank} dimensions but d_model is {d}; "
            "use a lower init order or a wider embedding"
        )
    with torch.no_grad():
        emb_w = model.embed.weight.detach().double().clone()  # (d, C*P)
        emb_b = model.embed.bias.detach().double()
        row_norm = float(emb_w.norm(dim=1).mean())
        basis = torch.from_numpy(vt[:rank].copy())  # (r, C*P), orthonormal rows
        emb_w[:rank] = basis * row_norm
        coords = torch.from_numpy(t) @ basis.T / row_norm  # (C_out, M, r)
        first = model.mlp[0]
        w1 = first.weight.detach().double().clone().reshape(-1, m, d)  # (H1, M, d)
        b1 = first.bias.detach().double().clone()
        for o in range(c):
            for u, sign in ((2 * o, 1.0), (2 * o + 1, -1.0)):
                w1[u] = 0.0
                w1[u, :, :rank] = sign * coords[o]
                b1[u] = sign * bias[o] - w1[u].sum(dim=0) @ emb_b
        model.embed.weight.copy_(emb_w)
        first.weight.copy_(w1.reshape(first.weight.shape))
        first.bias.copy_(b1)
        linears = [layer for layer in model.mlp if isinstance(layer, nn.Linear)]
        for layer in linears[1:-1]:  # hidden -> hidden: pass +f and -f through ReLU unchanged
            layer.weight[: 2 * c] = 0.0
            layer.bias[: 2 * c] = 0.0
            for o in range(c):
                layer.weight[2 * o, 2 * o], layer.weight[2 * o, 2 * o + 1] = 1.0, -1.0
                layer.weight[2 * o + 1, 2 * o], layer.weight[2 * o + 1, 2 * o + 1] = -1.0, 1.0
        out = linears[-1]
        out.weight.zero_()
        out.bias.zero_()
        for o in range(c):
            out.weight[o, 2 * o], out.weight[o, 2 * o + 1] = 1.0, -1.0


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

"""Training the Patch-MLP: the plain reference trainer and the exact fast (FFT) trainer.

Windows. The training segment ``(2, n)`` is min-max scaled with its own min and max.
The window starting at ``j`` covers samples ``j .. j+N-1`` and its target is both axes at
``j + N - 1 + horizon``. Temporal split at ``split = round(n * (1 - val_fraction))``:
training windows start at ``0 .. split-N-horizon`` (window and target before ``split``),
validation windows start at ``split .. n-N-horizon`` (entirely after it).

Trainers (same model, parameters, loss = MSE averaged over windows and both axes):

* ``plain``: random mini-batches of ``batch_size`` windows, ``model(x)``.
* ``fast``: one Adam step per chunk of ``chunk`` *contiguous* windows. The front end is a
  linear FIR bank (``fir.effective_filters``), so the first pre-activation of every
  window in the chunk is one FFT cross-correlation; gradients flow through the FFT into
  the embedding and first-layer weights. Chunk offsets and order are shuffled each epoch
  (every window once per epoch). Per epoch it makes ``batch_size / chunk`` as many Adam
  steps as the plain trainer, which is what limits its progress per epoch (taking the
  chunk's windows from several random places instead made no measurable difference).

Initialisation (``init``): ``random`` is PyTorch's default (the paper), trained with
``lr``. ``linear`` warm-starts from the least-squares linear predictor on the same scaled
training windows (:class:`forecast.linear.LinearForecaster`, orders ``init_orders``, the
best on validation, ridge ``init_ridge``), set exactly into the paper's architecture by
:func:`patch_mlp.init_linear_forecast`, then fine-tunes with ``finetune_lr``. Why: from a
random init the min-max-scaled windows (a common offset of ~0.5 on 4000 inputs) make the
first layer badly conditioned, and 50 epochs stay well above the linear predictor's
validation MSE (docs/measurements/training_quality/).

The validation loss is evaluated before the first step (epoch 0) and after every epoch;
the returned weights are the best of these, so with ``init: linear`` they are never worse
on validation than the linear warm start. Validation loss is always computed with the
exact FFT path (no_grad, blocked).
"""

from __future__ import annotations

import logging
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ..config import schema_default
from ..errors import ConfigError, DataError
from . import fir
from .patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig, init_linear_forecast

log = logging.getLogger(__name__)

REPO_ROOT = Path(__file__).resolve().parents[3]


@dataclass
class TrainResult:
    """The trained model (best-validation weights), its scaler and the training history."""

    model: PatchMLP
    scaler: MinMaxScaler
    history: dict = field(default_factory=dict)


@dataclass(frozen=True)
class WindowSplit:
    """Window counts of the temporal split (see the module docstring)."""

    split: int  # first validation sample
    n_train: int  # training windows start at 0 .. n_train-1
    n_val: int  # validation windows start at split .. split+n_val-1


def window_split(n: int, cfg: PatchMLPConfig) -> WindowSplit:
    """Temporal split of ``n`` samples into training and validation windows."""
    split = int(round(n * (1.0 - cfg.val_fraction)))
    span = cfg.window + cfg.horizon  # samples one window plus its target occupy
    n_train, n_val = split - span + 1, n - split - span + 1
    if n_train < 1 or n_val < 1:
        raise DataError(
            f"training segment of {n} samples is too short for window {cfg.window} + horizon {cfg.horizon} "
            f"on both sides of the {1 - cfg.val_fraction:.0%}/{cfg.val_fraction:.0%} split"
        )
    return WindowSplit(split, n_train, n_val)


def gather_windows(series: torch.Tensor, starts: torch.Tensor, cfg: PatchMLPConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Windows ``(B, C, N)`` starting at ``starts (B,)`` of ``series (C, n)`` and their targets ``(B, C)``."""
    idx = starts[:, None] + torch.arange(cfg.window, device=series.device)  # (B, N)
    x = series[:, idx].permute(1, 0, 2)  # (C, B, N) -> (B, C, N)
    y = series[:, starts + cfg.window - 1 + cfg.horizon].T  # (B, C)
    return x, y


def fast_filters(model: PatchMLP, length: int) -> tuple[torch.Tensor, torch.Tensor, int]:
    """Spectra of the effective filters for series pieces of ``length`` samples: ``(af, b, nfft)``."""
    a, b = fir.effective_filters(model)  # (H1, C, N), (H1,)
    nfft = fir.fft_size(length)
    return fir.filters_rfft(a, nfft), b, nfft


def fast_outputs(model: PatchMLP, piece: torch.Tensor, filters=None) -> torch.Tensor:
    """Model output for every full window of ``piece (C, L)``: ``(L - N + 1, C)``, exact.

    ``filters`` from :func:`fast_filters` (computed here when None) must have ``nfft >= L``.
    """
    if filters is None:
        filters = fast_filters(model, piece.shape[-1])
    af, b, nfft = filters
    pre = correlate_valid(piece, af, model.cfg.window, nfft) + b[:, None]  # (H1, W)
    return model.mlp[1:](pre.T)  # ReLU and the rest: (W, H1) -> (W, C)


def correlate_valid(piece: torch.Tensor, a_conj_f: torch.Tensor, n_taps: int, nfft: int) -> torch.Tensor:
    """Same result as :func:`fir.correlate_valid` for ``piece (C, L)``, about 30 % faster to train.

    The channel sum is a broadcast multiply-add instead of a complex einsum (which runs
    as ``F`` tiny batched matmuls on CPU, forward and backward).
    """
    length = piece.shape[-1]
    if length > nfft:
        raise ValueError(f"series length {length} exceeds nfft {nfft}")
    s_f = torch.fft.rfft(piece, n=nfft)  # (C, F)
    prod = (a_conj_f * s_f).sum(dim=-2)  # (H1, C, F) * (C, F) -> (H1, F)
    return torch.fft.irfft(prod, n=nfft)[..., : length - n_taps + 1]  # (H1, L - N + 1)


def fast_chunk(series: torch.Tensor, j0: int, j1: int, cfg: PatchMLPConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Series piece ``(C, j1-j0+N-1)`` holding windows ``j0 .. j1-1`` and their targets ``(j1-j0, C)``."""
    off = cfg.window - 1 + cfg.horizon
    return series[:, j0 : j1 + cfg.window - 1], series[:, j0 + off : j1 + off].T


def evaluate_fast(model: PatchMLP, series: torch.Tensor, first: int, count: int, block: int = 4096) -> float:
    """Mean squared error of windows ``first .. first+count-1`` of ``series (C, n)`` (exact FFT path)."""
    cfg = model.cfg
    was_training = model.training
    model.eval()
    total = 0.0
    with torch.no_grad():
        filters = fast_filters(model, min(block, count) + cfg.window - 1)
        for j0 in range(first, first + count, block):
            j1 = min(j0 + block, first + count)
            piece, target = fast_chunk(series, j0, j1, cfg)
            pred = fast_outputs(model, piece, filters)  # (W, C)
            total += float(((pred - target) ** 2).sum())
    model.train(was_training)
    return total / (count * cfg.channels)


def git_revision() -> str:
    """``git rev-parse HEAD`` of the repository, ``"unknown"`` when that fails."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    rev = out.stdout.strip()
    return rev if out.returncode == 0 and rev else "unknown"


from .device import resolve_device  # noqa: E402  (the one reading of model.device: auto | cpu | cuda)


def _plain_batches(rng: np.random.Generator, n_train: int, batch: int):
    perm = rng.permutation(n_train)
    for i in range(0, n_train, batch):
        yield perm[i : i + batch]


def _fast_chunks(rng: np.random.Generator, n_train: int, chunk: int) -> list[tuple[int, int]]:
    """Contiguous pieces covering windows ``0 .. n_train-1`` once, random offset and order."""
    r = int(rng.integers(0, chunk)) if n_train > chunk else 0
    bounds = sorted({0, n_train, *range(r, n_train, chunk)})
    chunks = list(zip(bounds[:-1], bounds[1:]))
    return [chunks[i] for i in rng.permutation(len(chunks))]


def linear_warm_start(model: PatchMLP, train_xy: np.ndarray, cfg: PatchMLPConfig) -> dict:
    """Fit the LS linear predictor on the training windows and set it into ``model`` exactly.

    Returns facts for the history: chosen order, its validation MSE (float64), seconds.
    """
    from ..forecast.linear import LinearForecaster

    if not any(1 <= p <= cfg.window for p in cfg.init_orders):
        raise ConfigError(f"model.init_orders {list(cfg.init_orders)}: need at least one order in 1..{cfg.window} (model.window)")
    t0 = time.perf_counter()
    lin = LinearForecaster(cfg.horizon, orders=cfg.init_orders, ridge=cfg.init_ridge, window=cfg.window,
                           val_fraction=cfg.val_fraction).fit(train_xy)
    p, c, n = lin.order, cfg.channels, cfg.window
    taps = np.zeros((c, c, n))  # (out axis, in axis, window position)
    lags = lin.coef[1:].reshape(p, c, c)  # (lag, in axis, out axis): row 1 + 2l + ci
    taps[:, :, n - p:] = lags[::-1].transpose(2, 1, 0)  # lag l sits at window position N-1-l
    init_linear_forecast(model, taps, lin.coef[0])
    return {"order": int(p), "orders": list(lin.orders), "ridge": lin.ridge, "val_mse": float(lin.val_mse.min()),
            "val_mse_per_order": lin.val_mse.tolist(), "seconds": time.perf_counter() - t0}


def train_patchmlp(
    train_xy: np.ndarray,
    ts: float,
    cfg: PatchMLPConfig,
    *,
    threads: int = schema_default("model.threads"),
    device: str = schema_default("model.device"),
    progress: bool = True,
    provenance: dict | None = None,
    init: tuple[PatchMLP, MinMaxScaler] | None = None,
) -> TrainResult:
    """Train a Patch-MLP on the training segment ``(2, n)``; return the best-validation model.

    ``init=(model, scaler)`` continues from a trained model (a copy of its weights, its
    scaler, learning rate ``cfg.lr``) instead of ``cfg.init``: fine-tuning on new data.
    ``best_epoch`` is 0 when no epoch beat the initial weights (e.g. the warm start).
    """
    from tqdm.auto import tqdm

    t_start = time.perf_counter()
    xy = np.asarray(train_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[0] != cfg.channels:
        raise DataError(f"training series must have shape ({cfg.channels}, n), got {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise DataError("training series has non-finite values")
    ws = window_split(xy.shape[1], cfg)
    torch.set_num_threads(int(threads))
    dev = resolve_device(device)
    scaler = MinMaxScaler.fit(xy) if init is None else init[1]
    series = torch.from_numpy(scaler.transform(xy).astype(np.float32)).to(dev)  # (C, n)

    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    model = PatchMLP(cfg)
    warm = None
    if init is not None:
        model.load_state_dict(init[0].state_dict())
        init_kind, lr = "given", cfg.lr
    elif cfg.init == "linear":
        warm = linear_warm_start(model, xy, cfg)
        init_kind, lr = "linear", cfg.finetune_lr
    else:
        init_kind, lr = "random", cfg.lr
    model = model.to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    steps_per_epoch = (
        -(-ws.n_train // cfg.batch_size) if cfg.trainer == "plain" else len(_fast_chunks(np.random.default_rng(0), ws.n_train, cfg.chunk))
    )
    sched = (
        torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, cfg.epochs * (steps_per_epoch + 1)))
        if cfg.lr_schedule == "cosine" else None
    )

    init_val = evaluate_fast(model, series, ws.split, ws.n_val)
    history: dict = {
        "trainer": cfg.trainer,
        "init": init_kind,
        "lr": lr,
        "linear_warm_start": warm,
        "init_val_loss": init_val,
        "init_elapsed_s": time.perf_counter() - t_start,
        "epoch": [],
        "train_loss": [],
        "val_loss": [],
        "epoch_seconds": [],
        "elapsed_s": [],
    }
    if warm is not None:
        log.info("patchmlp: linear warm start (order %d, LS validation MSE %.4e, %.1f s): model validation MSE %.4e",
                 warm["order"], warm["val_mse"], warm["seconds"], init_val)
    else:
        log.info("patchmlp: %s init: validation MSE %.4e", init_kind, init_val)
    best_val, best_epoch = init_val, 0
    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    bar = tqdm(range(cfg.epochs), desc=f"train patchmlp ({cfg.trainer})", disable=not progress, unit="epoch")
    for epoch in bar:
        t0 = time.perf_counter()
        model.train()
        total, count = 0.0, 0
        if cfg.trainer == "plain":
            for idx in _plain_batches(rng, ws.n_train, cfg.batch_size):
                starts = torch.from_numpy(idx).to(dev)
                x, y = gather_windows(series, starts, cfg)  # (B, C, N), (B, C)
                opt.zero_grad(set_to_none=True)
                loss = F.mse_loss(model(x), y)
                loss.backward()
                opt.step()
                if sched is not None:
                    sched.step()
                total += loss.item() * len(idx)
                count += len(idx)
        else:
            for j0, j1 in _fast_chunks(rng, ws.n_train, cfg.chunk):
                piece, y = fast_chunk(series, j0, j1, cfg)  # (C, L), (W, C)
                opt.zero_grad(set_to_none=True)
                loss = F.mse_loss(fast_outputs(model, piece), y)  # filters rebuilt: differentiable
                loss.backward()
                opt.step()
                if sched is not None:
                    sched.step()
                total += loss.item() * (j1 - j0)
                count += j1 - j0
        train_loss = total / count
        val_loss = evaluate_fast(model, series, ws.split, ws.n_val)
        dt = time.perf_counter() - t0
        history["epoch"].append(epoch + 1)
        history["train_loss"].append(train_loss)
        history["val_loss"].append(val_loss)
        history["epoch_seconds"].append(dt)
        history["elapsed_s"].append(time.perf_counter() - t_start)
        if val_loss < best_val:
            best_val, best_epoch = val_loss, epoch + 1
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        bar.set_postfix(epoch=epoch + 1, train=f"{train_loss:.3e}", val=f"{val_loss:.3e}")
        log.info("patchmlp epoch %d/%d: train MSE %.4e, validation MSE %.4e%s, %.1f s (%.0f s in all)",
                 epoch + 1, cfg.epochs, train_loss, val_loss, " (best)" if best_epoch == epoch + 1 else "", dt,
                 history["elapsed_s"][-1])
    model.load_state_dict(best_state)
    model.eval()
    history.update(
        total_seconds=time.perf_counter() - t_start,
        best_epoch=best_epoch,
        best_val_loss=best_val,
        threads=int(threads),
        device=str(dev),
        torch_version=torch.__version__,
        git_revision=git_revision(),
        provenance=dict(provenance or {}),
        config=cfg.to_dict(),
        n_parameters=model.n_parameters(),
        n_train_windows=ws.n_train,
        n_val_windows=ws.n_val,
        split=ws.split,
        ts=float(ts),
    )
    return TrainResult(model=model.cpu(), scaler=scaler, history=history)

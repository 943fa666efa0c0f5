"""Control-aware training: the Patch-MLP trained on the residual the mirror leaves, not on forecast MSE.

One trainer, two uses (DESIGN section 5, "Control-aware learning"):

* **neural feedforward**: the network's output is the mirror command ``u[k]`` from the
  window that ends at ``k - L`` (``L = timing.latency_samples``); the residual is
  ``d - G u`` through the mirror model ``G``;
* **control-aware forecaster**: the output is the PID reference (the forecast of
  ``d[k + lead]`` from the window ending at ``k + lead - horizon``); the residual is
  ``d - T ref`` through the closed PID-mirror loop ``T = C G / (1 + C G)`` (LTI).

Either way the residual is ``s - g * y`` with ``y`` the model output series and ``g`` a
truncated causal impulse response (:mod:`model.mirror_loss`); several responses at once
(drawn mirrors: the robust variants) average their residual powers.

Items and split. The model's input window of item ``j`` starts at ``j``; the residual
sample it is judged on is ``k = j + N - 1 + D + T`` (``D`` the output's dead time, ``T``
the response history), which needs the outputs of windows ``j .. j + T``. The temporal
80/20 split is the forecaster's (:func:`model.train.window_split` with an item span of
``N + D + T``): training items lie entirely before ``split``, validation items after.
One Adam step per chunk of contiguous items, shuffled as :func:`model.train._fast_chunks`;
the outputs of a chunk come from the exact FFT front end (:func:`model.train.fast_outputs`).
The validation loss is measured before the first step (epoch 0: the warm start) and
after every epoch; the best weights are kept, so the result is never worse on validation
than its warm start. Losses are in min-max scaled units (the physical residual / span).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

import numpy as np
import torch

from ..config import schema_default
from ..errors import ConfigError, DataError
from .mirror_loss import CausalResponse, residual_power, scaled_offset
from .patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig, init_linear_forecast
from .train import TrainResult, _fast_chunks, fast_filters, fast_outputs, git_revision, window_split

log = logging.getLogger(__name__)


@dataclass
class ControlTrainConfig:
    """Settings of one control-aware training run (config section ``control_learning``; defaults: the schema's)."""

    epochs: int = schema_default("control_learning.epochs")  # passes over the training items
    lr: float = schema_default("control_learning.lr")  # Adam learning rate (from a warm start: small)
    lr_schedule: str = schema_default("control_learning.lr_schedule")  # "constant" or "cosine" (per step, to 0 over all epochs)
    chunk: int = schema_default("control_learning.chunk")  # contiguous items per Adam step
    max_seconds: float = schema_default("control_learning.max_seconds")  # stop after the epoch that passes this wall time (0: no limit)
    seed: int = schema_default("control_learning.seed")

    def __post_init__(self):
        if int(self.epochs) < 0:
            raise ConfigError(f"control_learning.epochs: expected >= 0, got {self.epochs}")
        if not self.lr > 0:
            raise ConfigError(f"control_learning.lr: expected > 0, got {self.lr}")
        if self.lr_schedule not in ("constant", "cosine"):
            raise ConfigError(f"control_learning.lr_schedule: expected constant or cosine, got {self.lr_schedule!r}")
        if int(self.chunk) < 1:
            raise ConfigError(f"control_learning.chunk: expected >= 1, got {self.chunk}")
        if self.max_seconds < 0:
            raise ConfigError(f"control_learning.max_seconds: expected >= 0, got {self.max_seconds}")
        self.epochs, self.chunk = int(self.epochs), int(self.chunk)


#: the trained model (best-validation weights), its scaler and the history: the forecaster trainer's result type
ControlTrainResult = TrainResult


@dataclass(frozen=True)
class ItemLayout:
    """Where items sit in the series (see the module docstring)."""

    window: int  # N
    dead: int  # D: output y[k] comes from the window ending at k - D
    history: int  # T: response history

    @property
    def target_offset(self) -> int:
        """``k - j``: residual sample of item ``j``."""
        return self.window - 1 + self.dead + self.history

    def split(self, n: int, cfg: PatchMLPConfig):
        """:func:`model.train.window_split` with the item span ``N + D + T``."""
        try:
            return window_split(n, dataclasses.replace(cfg, horizon=self.dead + self.history))
        except DataError:
            raise DataError(
                f"training segment of {n} samples is too short: each side of the {1 - cfg.val_fraction:.0%}/"
                f"{cfg.val_fraction:.0%} split needs window {self.window} + dead time {self.dead} + response "
                f"history {self.history} samples"
            ) from None

    def chunk(self, series: torch.Tensor, j0: int, j1: int, cfg: PatchMLPConfig):
        """Input piece ``(C, j1 - j0 + T + N - 1)`` and target residual samples ``(C, j1 - j0)``."""
        off = self.target_offset
        return series[:, j0 : j1 + self.history + self.window - 1], series[:, j0 + off : j1 + off]


def chunk_loss(model: PatchMLP, series, j0, j1, layout: ItemLayout, response: CausalResponse, offset, filters=None):
    """Mean residual power of items ``j0 .. j1-1`` (differentiable unless under no_grad)."""
    piece, target = layout.chunk(series, j0, j1, model.cfg)
    y = fast_outputs(model, piece, filters).T  # (C, j1 - j0 + T): outputs of windows j0 .. j1 + T - 1
    return residual_power(target, y, response, offset)


def evaluate_residual(model: PatchMLP, series: torch.Tensor, first: int, count: int, layout: ItemLayout,
                      response: CausalResponse, offset, block: int = 8192) -> np.ndarray:
    """Residual power per axis ``(C,)`` (scaled units, mean over responses) of items ``first .. first+count-1``."""
    was = model.training
    model.eval()
    total = torch.zeros(model.cfg.channels, dtype=torch.float64)
    with torch.no_grad():
        filters = fast_filters(model, min(block, count) + layout.history + model.cfg.window - 1)
        for j0 in range(first, first + count, block):
            j1 = min(j0 + block, first + count)
            piece, target = layout.chunk(series, j0, j1, model.cfg)
            y = fast_outputs(model, piece, filters).T
            m = response.valid(y)
            if offset is not None:
                m = m + offset[..., None]
            r2 = ((target - m) ** 2).double()  # ([R,] C, W)
            total += r2.sum(dim=-1).mean(dim=0) if response.stacked else r2.sum(dim=-1)
    model.train(was)
    return (total / count).numpy()


def train_through(
    model: PatchMLP,
    scaler: MinMaxScaler,
    train_xy: np.ndarray,
    response: CausalResponse,
    dead: int,
    tcfg: ControlTrainConfig,
    *,
    name: str,
    threads: int = schema_default("model.threads"),
    progress: bool = False,
    provenance: dict | None = None,
) -> ControlTrainResult:
    """Fine-tune ``model`` (already warm-started) on the residual ``s - g * y`` of ``train_xy (2, n)``.

    ``scaler`` is the forecaster's (min-max of the whole training segment), ``dead`` the
    output's dead time ``D`` in samples. Returns the best-validation weights.
    """
    t_start, c_start = time.perf_counter(), time.process_time()
    cfg = model.cfg
    xy = np.asarray(train_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[0] != cfg.channels or not np.all(np.isfinite(xy)):
        raise DataError(f"{name}: training series must be a finite ({cfg.channels}, n) array, got shape {xy.shape}")
    torch.set_num_threads(int(threads))
    layout = ItemLayout(cfg.window, int(dead), response.history)
    ws = layout.split(xy.shape[1], cfg)
    dtype = next(model.parameters()).dtype
    response.to(dtype)
    series = torch.from_numpy(scaler.transform(xy)).to(dtype)  # (C, n)
    offset = scaled_offset(response, scaler.lo, scaler.hi)
    offset = None if float(offset.abs().max()) == 0.0 else offset
    span2 = (scaler.hi - scaler.lo) ** 2

    torch.manual_seed(tcfg.seed)
    rng = np.random.default_rng(tcfg.seed)
    opt = torch.optim.Adam(model.parameters(), lr=tcfg.lr)
    n_steps = len(_fast_chunks(np.random.default_rng(0), ws.n_train, tcfg.chunk))
    sched = (torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, tcfg.epochs * (n_steps + 1)))
             if tcfg.lr_schedule == "cosine" else None)

    init_val = evaluate_residual(model, series, ws.split, ws.n_val, layout, response, offset)
    history: dict = {
        "name": name, "loss": "mean residual power through the response (scaled units)",
        "init_val_loss": float(init_val.mean()), "init_val_power": (init_val * span2).tolist(),
        "epoch": [], "train_loss": [], "val_loss": [], "val_power": [], "epoch_seconds": [], "elapsed_s": [],
        "cpu_s": [],  # process CPU time (all threads): the cost on a shared machine
        "init_elapsed_s": time.perf_counter() - t_start,
    }
    log.info("%s: warm start: validation residual power %.4e (scaled)", name, init_val.mean())
    best_val, best_epoch = float(init_val.mean()), 0
    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    for epoch in range(tcfg.epochs):
        t0 = time.perf_counter()
        model.train()
        total, count = 0.0, 0
        for j0, j1 in _fast_chunks(rng, ws.n_train, tcfg.chunk):
            opt.zero_grad(set_to_none=True)
            loss = chunk_loss(model, series, j0, j1, layout, response, offset)
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
            total += loss.item() * (j1 - j0)
            count += j1 - j0
        val = evaluate_residual(model, series, ws.split, ws.n_val, layout, response, offset)
        v = float(val.mean())
        history["epoch"].append(epoch + 1)
        history["train_loss"].append(total / max(count, 1))
        history["val_loss"].append(v)
        history["val_power"].append((val * span2).tolist())
        history["epoch_seconds"].append(time.perf_counter() - t0)
        history["elapsed_s"].append(time.perf_counter() - t_start)
        history["cpu_s"].append(time.process_time() - c_start)
        if v < best_val:
            best_val, best_epoch = v, epoch + 1
            best_state = {k: t.detach().clone() for k, t in model.state_dict().items()}
        log.info("%s epoch %d/%d: train %.4e, validation %.4e%s, %.1f s (%.0f s, %.0f CPU s in all)", name,
                 epoch + 1, tcfg.epochs, history["train_loss"][-1], v, " (best)" if best_epoch == epoch + 1 else "",
                 history["epoch_seconds"][-1], history["elapsed_s"][-1], history["cpu_s"][-1])
        if tcfg.max_seconds and history["elapsed_s"][-1] >= tcfg.max_seconds:
            log.info("%s: stopping after epoch %d (control_learning.max_seconds=%g)", name, epoch + 1, tcfg.max_seconds)
            break
    model.load_state_dict(best_state)
    model.eval()
    history.update(
        best_epoch=best_epoch, best_val_loss=best_val,
        best_val_power=(history["val_power"][best_epoch - 1] if best_epoch else history["init_val_power"]),
        total_seconds=time.perf_counter() - t_start, total_cpu_seconds=time.process_time() - c_start, threads=int(threads), torch_version=torch.__version__,
        git_revision=git_revision(), provenance=dict(provenance or {}), train_config=dataclasses.asdict(tcfg),
        model_config=cfg.to_dict(), n_parameters=model.n_parameters(), n_train_items=ws.n_train,
        n_val_items=ws.n_val, split=ws.split, dead_samples=int(dead), response_taps=response.taps,
        n_responses=int(response.g.shape[0]),
    )
    return ControlTrainResult(model=model, scaler=scaler, history=history)


# ---- the neural feedforward's warm start -------------------------------------------------
def feedforward_model_config(model_cfg: PatchMLPConfig, L: int) -> PatchMLPConfig:
    """The forecaster's architecture with its output ``L`` samples after the window: the command's dead time."""
    return dataclasses.replace(model_cfg, horizon=int(L))


def fir_as_scaled_linear(h: np.ndarray, window: int, scaler: MinMaxScaler) -> tuple[np.ndarray, np.ndarray]:
    """The linear FF ``u[k] = sum_j h[j] d[k - L - j]`` in min-max units: taps ``(C, C, N)`` and bias ``(C,)``.

    With ``d = lo + span s`` and ``u = lo + span u_s`` per axis:
    ``u_s[k] = sum_j h[j] s[k - L - j] + lo (sum_j h[j] - 1) / span``; tap ``j`` sits at
    window position ``N - 1 - j`` (the window ends at ``k - L``), no cross-axis terms.
    """
    h = np.asarray(h, dtype=np.float64)
    c, taps = h.shape
    if taps > window:
        raise ConfigError(f"control.feedforward.taps={taps} exceeds model.window={window}")
    t = np.zeros((c, c, window))
    for o in range(c):
        t[o, o, window - taps :] = h[o, ::-1]
    span = scaler.hi - scaler.lo
    bias = scaler.lo * (h.sum(axis=1) - 1.0) / span
    return t, bias


def warm_start_feedforward(model: PatchMLP, h: np.ndarray, scaler: MinMaxScaler) -> None:
    """Set ``model`` so that it outputs the linear FF command exactly (``patch_mlp.init_linear_forecast``)."""
    taps, bias = fir_as_scaled_linear(h, model.cfg.window, scaler)
    init_linear_forecast(model, taps, bias)


def _responses(systems, tol: float) -> CausalResponse:
    """One response (a single TF) or a stacked set (a list of TFs)."""
    from .mirror_loss import impulse_response

    if isinstance(systems, (list, tuple)):
        return CausalResponse([impulse_response(s, tol) for s in systems])
    return CausalResponse(impulse_response(systems, tol))


def train_feedforward_neural(
    train_xy: np.ndarray,
    ts: float,
    model_cfg: PatchMLPConfig,
    mirrors,
    L: int,
    tcfg: ControlTrainConfig,
    *,
    taps: int = schema_default("control_learning.warm_taps"),  # the warm start FIR's taps
    ridge: float = schema_default("control.feedforward.ridge"),
    response_tol: float = schema_default("control_learning.response_tol"),
    name: str = "feedforward_neural",
    threads: int = schema_default("model.threads"),
    progress: bool = False,
    provenance: dict | None = None,
):
    """The neural feedforward: Patch-MLP command from the window ending at ``k - L``, trained on ``d - G u``.

    ``mirrors``: the mirror model (a TF at ``ts``), or a list of drawn mirrors (the robust
    variant: mean residual power over them, warm start from the robust linear FF fitted on
    the same draws). The linear warm start is fitted on the training part only (samples
    before the split), so the validation comparison with it is fair. Returns
    ``(ControlTrainResult, FeedforwardFIR warm start)``; the history holds the warm start's
    validation residual power (``init_val_power``, physical units^2 per axis).
    """
    from ..control.robust_feedforward import fit_robust_feedforward

    xy = np.asarray(train_xy, dtype=np.float64)
    scaler = MinMaxScaler.fit(xy)
    mcfg = feedforward_model_config(model_cfg, L)
    split = int(round(xy.shape[1] * (1.0 - mcfg.val_fraction)))
    t0 = time.perf_counter()
    fir = fit_robust_feedforward(xy[:, :split], list(mirrors) if isinstance(mirrors, (list, tuple)) else [mirrors],
                                 L, taps, ridge)
    t_fir = time.perf_counter() - t0
    torch.manual_seed(tcfg.seed)
    model = PatchMLP(mcfg)
    warm_start_feedforward(model, fir.h, scaler)
    res = train_through(model, scaler, xy, _responses(mirrors, response_tol), L, tcfg, name=name, threads=threads,
                        progress=progress, provenance=provenance)
    res.history.update(kind="feedforward", lag=int(L), warm_start="linear feedforward (LS on the training part)",
                       warm_fir_seconds=t_fir, warm_fir_taps=int(taps), warm_fir_ridge=float(ridge), ts=float(ts))
    return res, fir


def train_control_forecaster(
    train_xy: np.ndarray,
    ts: float,
    model: PatchMLP,
    scaler: MinMaxScaler,
    closed_loop,
    horizon: int,
    lead: int,
    tcfg: ControlTrainConfig,
    *,
    response_tol: float = schema_default("control_learning.response_tol"),
    name: str = "patchmlp_control",
    threads: int = schema_default("model.threads"),
    progress: bool = False,
    provenance: dict | None = None,
) -> ControlTrainResult:
    """Fine-tune a trained forecaster on the closed-loop residual ``d - T ref`` of the PID it feeds.

    ``closed_loop``: ``T = C G / (1 + C G)`` (``ServoLoop.closed_loop()[0]``); the reference
    at ``k`` is the forecast of ``d[k + lead]`` from the window ending at ``k + lead - horizon``
    (dead time ``horizon - lead``). ``model``/``scaler``: the forecaster checkpoint (its
    scaler is kept: the model's inputs do not change). The warm start's validation loss is
    the Patch-MLP PID's own closed-loop residual power.
    """
    if model.cfg.horizon != int(horizon):
        raise ConfigError(f"{name}: forecaster trained for horizon {model.cfg.horizon}, model.horizon is {horizon}")
    dead = int(horizon) - int(lead)
    res = train_through(model, scaler, train_xy, _responses(closed_loop, response_tol), dead, tcfg, name=name,
                        threads=threads, progress=progress, provenance=provenance)
    res.history.update(kind="forecaster", lag=dead, lead=int(lead), horizon=int(horizon),
                       warm_start="trained forecaster checkpoint", ts=float(ts))
    return res

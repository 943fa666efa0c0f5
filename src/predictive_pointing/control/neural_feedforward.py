"""Controllers of control-aware learning: neural feedforward, robust FFs, the control-aware forecaster's PID.

* ``feedforward_neural`` / ``feedforward_neural_robust`` (:class:`NeuralFeedforward`): the
  Patch-MLP command ``u[k]`` from the window ending at ``k - L``, trained through the
  mirror (``model/control_train.py``); checkpoint ``models/<name>.pt``. The whole segment
  is computed at once by the FFT overlap-save path (``model/fast_infer.py``; ``method
  "plain"`` runs every window on its own). Before the first full window (``warmup = N - 1
  + L`` samples) the command is the linear FF it was warm-started from (stored in the
  checkpoint), so the mirror starts as the linear FF's would.
* ``feedforward_robust``: the linear FF fitted on drawn mirrors (``models/feedforward_robust.npz``),
  the same :class:`~.controllers.Feedforward` as the linear one.
* ``patchmlp_control``: the predictive PID fed by the forecaster fine-tuned on the closed-loop
  residual (``models/patchmlp_control.pt``, a Patch-MLP forecaster checkpoint).

State: a neural feedforward has none that depends on its own commands or on the mirror (the
command at ``k`` is the network, or the linear warm start, on the signal window ending at
``k - L``; :meth:`NeuralFeedforwardModel.streaming` keeps only that window). So with an actuator
(``actuator.enabled``) clipping its commands afterwards (``controllers.run_faulted``) is exactly
the per-sample loop with the actuator in it: there is no internal mirror state to tell what the
mirror did (tested; docs/faults.md, "Saturation and the model-based controllers").
``feedforward_robust`` (an FIR on the signal, :class:`~.controllers.Feedforward`) likewise;
``patchmlp_control`` is a predictive PID (the PID's anti-windup).

Causality: the command at ``k`` depends on ``xy[:, :k - L + 1]`` only. The plain path
meets that exactly; the FFT path computes a block of windows at once, so a change after
``k - L`` moves earlier commands by float rounding only (~1e-7 of the command's scale).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import schema_default
from ..errors import CheckpointError, ConfigError
from .controllers import Controller, Feedforward, Loop, PredictivePID, Result
from .registry import register

#: ``kind`` stored in a neural feedforward checkpoint (a forecaster checkpoint lacks it)
KIND = "feedforward"
METHODS = ("fast", "plain")


class NeuralFeedforwardModel:
    """A trained neural feedforward: Patch-MLP, scaler, dead time ``L`` and its linear warm start."""

    def __init__(self, model, scaler, L: int, warm_h: np.ndarray, ts: float,
                 method: str = schema_default("control_learning.inference")):
        if method not in METHODS:
            raise ConfigError(f"neural feedforward: method must be one of {', '.join(METHODS)}, got {method!r}")
        if int(model.cfg.horizon) != int(L):
            raise ConfigError(f"neural feedforward: model output offset {model.cfg.horizon} != dead time L={L}")
        self.model, self.scaler, self.L, self.ts, self.method = model.eval(), scaler, int(L), float(ts), method
        self.warm_h = np.asarray(warm_h, dtype=float)

    @classmethod
    def load(cls, path: str | os.PathLike,
             method: str = schema_default("control_learning.inference")) -> "NeuralFeedforwardModel":
        from ..model.checkpoint import load_checkpoint

        model, scaler, meta = load_checkpoint(path)
        if meta.get("kind") != KIND or "lag" not in meta or "warm_h" not in meta:
            raise CheckpointError(f"{path}: not a neural feedforward checkpoint (kind {meta.get('kind')!r}, needs lag, warm_h)")
        return cls(model, scaler, int(meta["lag"]), np.asarray(meta["warm_h"], dtype=float), meta["ts"], method)

    def save(self, path: str | os.PathLike, extra: dict | None = None) -> None:
        from ..model.checkpoint import save_checkpoint

        save_checkpoint(path, self.model, self.scaler, self.ts,
                        extra={"kind": KIND, "lag": self.L, "warm_h": self.warm_h.tolist(), **(extra or {})})

    @property
    def warmup(self) -> int:
        return self.model.cfg.window - 1 + self.L

    def streaming(self, **kwargs):
        """The real-time path: a :class:`~..model.streaming.StreamingPredictor` of this network.

        The network is the Patch-MLP with output offset ``L``, so ``push(x[k])`` returns the
        command ``u[k + L]`` (to be applied ``L`` samples later), at the forecaster's cost.
        """
        from ..model.streaming import StreamingPredictor

        return StreamingPredictor(self.model, self.scaler, horizon=self.L, **kwargs)

    def linear_command(self, xy: np.ndarray) -> np.ndarray:
        from .feedforward import FeedforwardFIR

        return FeedforwardFIR(h=self.warm_h, L=self.L, ts=self.ts).command(xy)

    def command(self, xy: np.ndarray) -> np.ndarray:
        """Mirror command ``u (2, n)``: the network from ``warmup`` on, the linear warm start before."""
        xy = np.asarray(xy, dtype=np.float64)
        n, w = xy.shape[1], self.warmup
        u = self.linear_command(xy)
        if n <= w:
            return u
        scaled = np.ascontiguousarray(self.scaler.transform(xy[:, : n - self.L]), dtype=np.float32)
        if self.method == "fast":
            from ..model.fast_infer import predict_windows_fast

            cols = predict_windows_fast(self.model, scaled)
        else:
            from ..model.infer import predict_windows_plain

            cols = predict_windows_plain(self.model, scaled)
        u[:, w:] = self.scaler.inverse(np.asarray(cols, dtype=np.float64))  # window j -> command at j + N - 1 + L
        return u


class NeuralFeedforward(Controller):
    """The neural feedforward as a controller: command straight to the mirror, no PID, no mirror state
    (an actuator clips its commands afterwards, exactly: module docstring)."""

    #: not linear (ReLU), but open loop and time-invariant: the whole-segment simulation is exact
    lti = False

    def __init__(self, net: NeuralFeedforwardModel, name: str = "feedforward_neural"):
        self.net = net
        self.name = name

    @property
    def warmup(self) -> int:
        return self.net.warmup

    def lag(self, loop: Loop) -> int:
        return self.net.L

    def run(self, xy, loop, done=None) -> Result:
        from .feedforward import mirror_filter

        u = self.net.command(xy)
        return Result(command=u, mirror=mirror_filter(u, loop.mirror))


# ---- factories (control/registry.py imports this module) -------------------------------
def _models_dir(art, name: str) -> Path:
    if art.models_dir is None:
        raise ConfigError(f"controller {name!r} needs the models folder (models/{name}.*), none was given")
    return Path(art.models_dir)


def _check_timing(path, L: int, ts: float, loop: Loop) -> None:
    if L != loop.timing.latency_samples or not np.isclose(ts, loop.ts, rtol=1e-6):
        raise ConfigError(f"{path}: trained with L={L}, ts={ts}; the segment needs L={loop.timing.latency_samples}, ts={loop.ts}")


def _neural(name: str):
    def factory(cfg: dict, art, loop: Loop) -> Controller:
        path = _models_dir(art, name) / f"{name}.pt"
        net = NeuralFeedforwardModel.load(path, method=cfg["control_learning"]["inference"])
        _check_timing(path, net.L, net.ts, loop)
        return NeuralFeedforward(net, name=name)

    return factory


register("feedforward_neural")(_neural("feedforward_neural"))
register("feedforward_neural_robust")(_neural("feedforward_neural_robust"))


@register("feedforward_robust")
def _feedforward_robust(cfg: dict, art, loop: Loop) -> Controller:
    from .feedforward import FeedforwardFIR

    path = _models_dir(art, "feedforward_robust") / "feedforward_robust.npz"
    ff = FeedforwardFIR.load(path)
    _check_timing(path, ff.L, ff.ts, loop)
    return Feedforward(ff, name="feedforward_robust")


@register("patchmlp_control")
def _patchmlp_control(cfg: dict, art, loop: Loop) -> Controller:
    from ..forecast.patchmlp_forecaster import PatchMLPForecaster

    path = _models_dir(art, "patchmlp_control") / "patchmlp_control.pt"
    f = PatchMLPForecaster.from_checkpoint(path, method=cfg["control_learning"]["inference"], horizon=loop.timing.horizon)
    return PredictivePID("patchmlp_control", f)

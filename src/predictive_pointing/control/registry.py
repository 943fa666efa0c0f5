"""Names -> controllers: the loop tuned by ``tune`` and every configured controller.

Every segment is simulated with the traditional PID, one predictive PID per forecast
(``predictors`` plus the oracle), and the controllers named by the config's
``controllers`` list, each built by a factory of :data:`FACTORIES` from the tuned
artefacts (``control/``, ``models/``). A new controller adds one entry there.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import ConfigError, DataError
from .controllers import Controller, Feedforward, Loop, PredictivePID, TraditionalPID


@dataclass
class Artefacts:
    """What the factories may build controllers from."""

    control_dir: Path  # pid.json, feedforward.npz, ... (tune stage)
    models_dir: Path | None = None  # patchmlp.pt, linear.npz, ... (train stages)
    forecasts: dict = field(default_factory=dict)  # predictor name -> precomputed (2, n) forecast
    warmup: int = 0  # samples before the forecasts exist
    segment_id: str | None = None  # the segment being simulated (for per-segment artefacts)

    def pid_info(self) -> dict:
        return read_pid_info(self.control_dir / "pid.json")


def read_pid_info(path: str | Path) -> dict:
    """The tune stage's ``pid.json`` as a dict (gains, timing, mirror, margins)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: PID file not found (run the tune stage first)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None


def load_loop(control_dir: str | Path, ts: float, cfg: dict | None = None) -> Loop:
    """The :class:`Loop` tuned on the training segment, checked against the segment's ``ts``."""
    from .mirror import mirror_discrete
    from .pid import PIDGains
    from .timing import TimingModel

    path = Path(control_dir) / "pid.json"
    info = read_pid_info(path)
    tinfo = info["timing"]
    if not np.isclose(ts, float(tinfo["ts"]), rtol=1e-6):
        raise ConfigError(f"{path}: tuned at ts={tinfo['ts']} s, the segment has ts={ts} s")
    timing = TimingModel.from_dict({**tinfo, "ts": ts}).check()
    if cfg is not None and int(cfg["model"]["horizon"]) != timing.horizon:
        raise ConfigError(f"model.horizon={cfg['model']['horizon']} but {path} was tuned with horizon={timing.horizon}")
    mirror = mirror_discrete(info["mirror"]["f_hz"], info["mirror"]["zeta"], ts)  # coefficients only: no python-control
    return Loop(ts=ts, timing=timing, mirror=mirror, gains=PIDGains.from_dict(info))


def _feedforward(cfg: dict, art: Artefacts, loop: Loop) -> Controller:
    from .feedforward import FeedforwardFIR

    path = art.control_dir / "feedforward.npz"
    ff = FeedforwardFIR.load(path)
    if ff.L != loop.timing.latency_samples or not np.isclose(ff.ts, loop.ts, rtol=1e-6):
        raise ConfigError(f"{path}: fitted with L={ff.L}, ts={ff.ts}; the segment needs L={loop.timing.latency_samples}, ts={loop.ts}")
    return Feedforward(ff)


#: controller name -> factory(cfg, artefacts, loop)
FACTORIES: dict[str, Callable[[dict, Artefacts, Loop], Controller]] = {
    "feedforward": _feedforward,
}


def register(name: str):
    """Decorator: add a factory to :data:`FACTORIES` under ``name``."""

    def deco(fn):
        FACTORIES[name] = fn
        return fn

    return deco


def _load_plugins() -> None:
    """Import the modules whose factories register themselves (kept lazy: heavy imports)."""
    import importlib

    for mod in PLUGIN_MODULES:
        importlib.import_module(mod, __package__)


#: modules that register factories on import (relative to this package)
PLUGIN_MODULES: tuple[str, ...] = (".neural_feedforward", ".adaptive", ".supervisor", ".mirror_id", ".lqg")


def build_controllers(cfg: dict, art: Artefacts, loop: Loop) -> list[Controller]:
    """Traditional PID, one predictive PID per forecast, then the config's ``controllers``."""
    _load_plugins()
    out: list[Controller] = [TraditionalPID()]
    for name, f in art.forecasts.items():
        out.append(PredictivePID(name, f, warmup=art.warmup, horizon=loop.timing.horizon))
    for name in cfg["controllers"]:
        if name not in FACTORIES:
            raise ConfigError(f"controllers: unknown controller {name!r}, expected one of {', '.join(sorted(FACTORIES))}")
        out.append(FACTORIES[name](cfg, art, loop))
    for c in out[1 + len(art.forecasts):]:
        c.check_lag(loop)
    return out

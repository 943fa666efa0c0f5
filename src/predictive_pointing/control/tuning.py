"""PID tuning: once, on the training segment, for the traditional PID, upstream or downstream.

Minimise the residual RMS ``d - m`` of both axes over the gains of eq. (1), with the
closed loop constrained to be stable (a penalty) and robust (``min |1 + L| >= s_min`` on a
dense frequency grid). The loop depends on the sensing (``control.sensing``):

* ``upstream`` (the paper's): the PID follows ``ref = timing.delayed(d)``, loop ``L = C G``;
* ``downstream``: the PID acts on the measured residual, the (fractional) delay ``D`` is
  inside the loop, ``L = C D G`` (:class:`~predictive_pointing.control.downstream.ResidualLoop`).

Nelder-Mead on the log gains ``(kp, ki, kd/Ts)`` from ``x0`` and the best points of a
coarse start grid (:data:`START_KP` x :data:`START_KI` x :data:`START_KDN`); each objective
evaluation is one ``lfilter`` over the segment. The same gains then serve every controller
of that sensing. Margins (gain, phase, delay) come from
:func:`~predictive_pointing.control.downstream.loop_margins`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..config import schema_default
from ..errors import ConfigError
from .closed_loop import ServoLoop, tf_coefficients
from .downstream import SENSING, LoopDivergence, ResidualLoop, delay_fir, loop_margins
from .pid import PIDGains, pid_coefficients, pid_tf

#: frequency grid (fraction of Nyquist, log-spaced) for the fast robustness check
_GRID = np.logspace(-4, 0, 1500)
#: coarse start grid of the tuner: kp, ki (per sample), kd / Ts (100 points, ranked by the objective)
START_KP = (0.03, 0.1, 0.3, 1.0, 3.0)
START_KI = (0.01, 0.05, 0.2, 1.0, 4.0)
START_KDN = (1e-3, 0.03, 1.0, 10.0)
#: kd / Ts of the start from x0 when x0 has no derivative action (log search needs > 0)
KDN_FROM_ZERO = 1e-2
#: objective of an unstable candidate: UNSTABLE_PENALTY * (1 + min(pole radius, 10)), far above any RMS ratio
UNSTABLE_PENALTY = 10.0
#: objective of a stable candidate that misses the robustness bound: MARGIN_PENALTY + shortfall
MARGIN_PENALTY = 5.0
#: bounds of the log gains searched (exp(-30) ~ 1e-13 .. exp(10) ~ 2e4)
LOG_GAIN_BOUNDS = (-30.0, 10.0)
#: Nelder-Mead tolerances on the log gains and on the objective (RMS ratio)
XATOL, FATOL = 1e-3, 1e-6


def schema_gains() -> PIDGains:
    """The fixed gains of the schema (``control.pid.kp/ki/kd`` defaults): the tuner's start when no ``x0`` is given."""
    return PIDGains(*(schema_default(f"control.pid.{k}") for k in ("kp", "ki", "kd")))


def _check_sensing(sensing: str) -> None:
    if sensing not in SENSING:
        raise ConfigError(f"control.sensing: expected one of {', '.join(SENSING)}, got {sensing!r}")


def _stability_margin_grid(gains: PIDGains, ts: float, bg: np.ndarray, ag: np.ndarray,
                           bd: np.ndarray | None = None) -> float:
    """``min |1 + C D G|`` on a dense grid up to Nyquist (``bd=None``: no delay): fast check in the optimiser.

    The reported margins come from :func:`~predictive_pointing.control.downstream.loop_margins`.
    """
    bc, ac = pid_coefficients(gains, ts)
    zinv = np.exp(-1j * np.pi * _GRID)
    loop = (np.polyval(bc[::-1], zinv) * np.polyval(bg[::-1], zinv)) / (
        np.polyval(ac[::-1], zinv) * np.polyval(ag[::-1], zinv)
    )
    if bd is not None:
        loop = loop * np.polyval(bd[::-1], zinv)
    return float(np.min(np.abs(1.0 + loop)))


def _rms_axes(r: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


class _Plant:
    """The traditional PID's loop of one sensing on one training segment (simulate, stability, margins)."""

    def __init__(self, xy, ts, mirror_tf, timing, sensing: str):
        _check_sensing(sensing)
        self.xy = np.atleast_2d(np.asarray(xy, dtype=float))
        self.ts, self.mirror, self.timing, self.sensing = float(ts), mirror_tf, timing, sensing
        self.bg, self.ag = tf_coefficients(mirror_tf)
        self.bd = delay_fir(timing.delay_samples) if sensing == "downstream" else None
        self.ref = timing.delayed(self.xy) if sensing == "upstream" else None

    def loop(self, gains: PIDGains):
        if self.sensing == "upstream":
            return ServoLoop(self.mirror, pid_tf(gains, self.ts))
        return ResidualLoop(self.mirror, gains, self.ts, self.timing.delay_samples)

    def mirror_position(self, loop) -> np.ndarray:
        if self.sensing == "upstream":
            return loop.simulate_mirror(self.ref)
        return loop.simulate(self.xy)[0]

    def grid_margin(self, gains: PIDGains) -> float:
        return _stability_margin_grid(gains, self.ts, self.bg, self.ag, self.bd)

    def margins(self, gains: PIDGains) -> dict:
        bc, ac = pid_coefficients(gains, self.ts)
        b_open = np.convolve(np.convolve(bc, self.bd if self.bd is not None else np.ones(1)), self.bg)
        a_open = np.convolve(ac, self.ag)
        n = max(b_open.size, a_open.size)
        a_cl = np.pad(a_open, (0, n - a_open.size)) + np.pad(b_open, (0, n - b_open.size))
        out = loop_margins(b_open, a_open, a_cl, self.ts)
        out["loop"] = "C G" if self.sensing == "upstream" else "C D G (delay inside the loop)"
        return out


def residual_rms(train_xy, ts, mirror_tf, timing, gains: PIDGains, valid_from: int = 0,
                 sensing: str = schema_default("control.sensing")) -> np.ndarray:
    """Per-axis RMS (about the mean) of the traditional PID's residual from ``valid_from`` on (inf if unstable)."""
    plant = _Plant(train_xy, ts, mirror_tf, timing, sensing)
    loop = plant.loop(gains)
    if not loop.is_stable():
        return np.full(plant.xy.shape[0], np.inf)
    return _rms_axes((plant.xy - plant.mirror_position(loop))[:, valid_from:])


def _json_float(x):
    x = float(x)
    return x if np.isfinite(x) else None


@dataclass
class PIDResult:
    """Gains with their loop margins and training residual RMS per axis, for one sensing."""

    gains: PIDGains
    margins: dict
    train_rms: list
    tuned: bool
    raw_rms: list = field(default_factory=list)
    optimiser: dict = field(default_factory=dict)
    sensing: str = schema_default("control.sensing")

    @property
    def stable(self) -> bool:
        return bool(self.margins.get("stable", False))

    def to_dict(self) -> dict:
        """JSON-ready dict (non-finite numbers, e.g. an infinite gain margin, become ``None``)."""
        margins = {k: (_json_float(v) if isinstance(v, (float, np.floating)) else v) for k, v in self.margins.items()}
        return {
            **self.gains.to_dict(),
            "sensing": self.sensing,
            "tuned": bool(self.tuned),
            "stable": self.stable,
            "margins": margins,
            "train_rms": [_json_float(v) for v in self.train_rms],
            "raw_rms": [float(v) for v in self.raw_rms],
            "optimiser": self.optimiser,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "PIDResult":
        inf_keys = ("gain_margin", "delay_margin")
        margins = {k: (float("inf") if v is None and k.startswith(inf_keys) else v) for k, v in d["margins"].items()}
        return cls(
            gains=PIDGains.from_dict(d),
            margins=margins,
            train_rms=[float("inf") if v is None else v for v in d.get("train_rms", [])],
            tuned=bool(d.get("tuned", False)),
            raw_rms=list(d.get("raw_rms", [])),
            optimiser=dict(d.get("optimiser", {})),
            sensing=str(d.get("sensing", "upstream")),  # files from before downstream sensing (not a config default)
        )


def evaluate_pid(train_xy, ts, mirror_tf, timing, gains: PIDGains, valid_from: int = 0, tuned=False, optimiser=None,
                 sensing: str = schema_default("control.sensing"), check: bool = True) -> PIDResult:
    """A :class:`PIDResult` for given gains (margins, training RMS); used for fixed gains too.

    ``check``: raise :class:`~predictive_pointing.control.downstream.LoopDivergence` (a
    ``ConfigError``) if the loop is unstable; otherwise return it flagged (``stable: false``,
    infinite training RMS), never simulated.
    """
    plant = _Plant(train_xy, ts, mirror_tf, timing, sensing)
    loop = plant.loop(gains)
    margins = plant.margins(gains)
    if not loop.is_stable() and check:
        where = "" if sensing == "upstream" else (
            f" with the {timing.delay_samples:.3f}-sample delay inside the loop (downstream sensing)")
        raise LoopDivergence(
            f"control.pid: gains kp={gains.kp:g}, ki={gains.ki:g}, kd={gains.kd:g} give an unstable closed loop{where} "
            f"(largest pole radius {loop.max_pole_radius():.4f})"
        )
    rms = residual_rms(plant.xy, ts, mirror_tf, timing, gains, valid_from, sensing)
    return PIDResult(
        gains=gains,
        margins=margins,
        train_rms=[float(v) for v in rms],
        tuned=tuned,
        raw_rms=[float(v) for v in _rms_axes(plant.xy[:, valid_from:])],
        optimiser=optimiser or {},
        sensing=sensing,
    )


def tune_pid(
    train_xy: np.ndarray,
    ts: float,
    mirror_tf,
    timing,
    x0: PIDGains | None = None,
    valid_from: int = 0,
    starts: int = schema_default("control.pid.starts"),
    maxiter: int = schema_default("control.pid.maxiter"),
    max_pole_radius: float = schema_default("control.pid.max_pole_radius"),
    min_stability_margin: float = schema_default("control.pid.min_stability_margin"),
    sensing: str = schema_default("control.sensing"),
) -> PIDResult:
    """Gains minimising the traditional PID's residual RMS (both axes) on ``train_xy (2, n)``.

    Stability is a hard constraint (penalty :data:`UNSTABLE_PENALTY`, growing with the pole
    radius, for radii ``>= max_pole_radius``). ``min_stability_margin`` adds the usual
    robustness constraint ``min |1 + L| >= s_min`` (sensitivity peak ``Ms = 1/s_min``; 0.5,
    Ms = 2, guarantees a gain margin >= 2 (6 dB) and a phase margin >= 29 deg) with
    ``L = C G`` upstream and ``C D G`` downstream. ``0`` means stability only (the RMS
    optimum then sits at GM ~ 3 dB, PM ~ 19 deg on PHELIX-like signals, a loop no one would
    run). The start grid ranks starts; Nelder-Mead runs from ``x0`` (default: the schema's
    fixed gains, :func:`schema_gains`) and the ``starts - 1`` best grid points; the best wins.
    """
    from scipy.optimize import minimize

    plant = _Plant(train_xy, ts, mirror_tf, timing, sensing)
    xy = plant.xy
    x0 = x0 or schema_gains()
    target = xy[:, valid_from:]
    raw = float(np.sqrt(np.mean(_rms_axes(target) ** 2)))
    scale = raw if raw > 0 else 1.0
    n_eval = [0]

    def gains_of(theta) -> PIDGains:
        kp, ki, kdn = np.exp(np.clip(theta, *LOG_GAIN_BOUNDS))
        return PIDGains(kp, ki, kdn * ts)

    def objective(theta):
        n_eval[0] += 1
        g = gains_of(theta)
        loop = plant.loop(g)
        radius = loop.max_pole_radius()
        if not np.isfinite(radius) or radius >= max_pole_radius:
            return UNSTABLE_PENALTY * (1.0 + min(radius, 10.0))
        if min_stability_margin > 0.0:
            sm = plant.grid_margin(g)
            if sm < min_stability_margin:
                return MARGIN_PENALTY + (min_stability_margin - sm)
        m = plant.mirror_position(loop)
        r = target - m[:, valid_from:]
        return float(np.sqrt(np.mean(_rms_axes(r) ** 2))) / scale

    grid = [(kp, ki, kdn) for kp in START_KP for ki in START_KI for kdn in START_KDN]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scored = sorted((objective(np.log(g)), g) for g in grid)
        kdn0 = x0.kd / ts if x0.kd > 0 else KDN_FROM_ZERO
        start_points = [(max(x0.kp, 1e-6), max(x0.ki, 1e-6), kdn0)] + [g for _, g in scored[: max(int(starts) - 1, 0)]]
        best = None
        runs = []
        for sp in start_points:
            res = minimize(
                objective,
                np.log(np.asarray(sp, dtype=float)),
                method="Nelder-Mead",
                options={"maxiter": int(maxiter), "maxfev": int(maxiter), "xatol": XATOL, "fatol": FATOL},
            )
            runs.append({"start": [float(v) for v in sp], "fun": float(res.fun), "nit": int(res.nit)})
            if best is None or res.fun < best.fun:
                best = res
    gains = gains_of(best.x)
    info = {
        "method": "Nelder-Mead on log(kp, ki, kd/Ts)",
        "objective": "residual RMS of both axes / raw RMS",
        "loop": "C G" if sensing == "upstream" else "C D G (delay inside the loop)",
        "best_objective": float(best.fun),
        "n_evaluations": int(n_eval[0]),
        "runs": runs,
        "max_pole_radius": max_pole_radius,
        "min_stability_margin": min_stability_margin,
        "valid_from": int(valid_from),
    }
    if best.fun >= MARGIN_PENALTY:
        raise LoopDivergence(
            f"control.pid.tune: no stable gains with min |1 + L| >= {min_stability_margin:g} found from the starts "
            f"tried ({sensing} sensing); set control.pid gains or lower control.pid.min_stability_margin"
        )
    return evaluate_pid(xy, ts, mirror_tf, timing, gains, valid_from, tuned=True, optimiser=info, sensing=sensing)


def pid_by_sensing(train_xy, ts, mirror_tf, timing, x0: PIDGains, valid_from: int, tune: bool, sensing: str,
                   **tuner) -> dict:
    """``{sensing: PIDResult}`` for both sensings: the configured one must be stable, the other is reported.

    With ``tune`` every sensing gets its own tuned gains (the downstream loop needs lower
    gains: the delay is inside it); without, the fixed gains ``x0`` are evaluated in both,
    and an unstable non-configured sensing is recorded (``stable: false``), not raised.
    ``tuner``: keyword arguments of :func:`tune_pid`.
    """
    _check_sensing(sensing)
    out = {}
    for s in SENSING:
        if tune:
            try:
                out[s] = tune_pid(train_xy, ts, mirror_tf, timing, x0=x0, valid_from=valid_from, sensing=s, **tuner)
            except LoopDivergence:
                if s == sensing:
                    raise
                out[s] = evaluate_pid(train_xy, ts, mirror_tf, timing, x0, valid_from, sensing=s, check=False)
        else:
            out[s] = evaluate_pid(train_xy, ts, mirror_tf, timing, x0, valid_from, sensing=s, check=s == sensing)
    return out

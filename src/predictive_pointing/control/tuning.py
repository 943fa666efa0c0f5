"""PID tuning: once, on the training segment, for the traditional PID.

Minimise the residual RMS ``d - m`` of both axes (ref = ``timing.delayed(d)``) over the
gains of eq. (1), with the closed loop constrained to be stable (a penalty; optionally
also minimum gain / phase margins). Nelder-Mead on the log gains ``(kp, ki, kd/Ts)`` from
a few starts; each objective evaluation is one ``lfilter`` over the segment. The same gains
then serve every controller.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .closed_loop import ServoLoop, tf_coefficients
from .pid import PIDGains, pid_coefficients, pid_tf

#: frequency grid (fraction of Nyquist, log-spaced) for the fast robustness check
_GRID = np.logspace(-4, 0, 1500)


def _stability_margin_grid(gains: PIDGains, ts: float, bg: np.ndarray, ag: np.ndarray) -> float:
    """``min |1 + C G|`` on a dense grid up to Nyquist: fast check inside the optimiser.

    The reported margins come from ``control.stability_margins`` (:meth:`ServoLoop.margins`).
    """
    bc, ac = pid_coefficients(gains, ts)
    zinv = np.exp(-1j * np.pi * _GRID)
    loop = (np.polyval(bc[::-1], zinv) * np.polyval(bg[::-1], zinv)) / (
        np.polyval(ac[::-1], zinv) * np.polyval(ag[::-1], zinv)
    )
    return float(np.min(np.abs(1.0 + loop)))


def _rms_axes(r: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


def residual_rms(train_xy, ts, mirror_tf, timing, gains: PIDGains, valid_from: int = 0) -> np.ndarray:
    """Per-axis RMS (about the mean) of the traditional PID's residual from ``valid_from`` on."""
    loop = ServoLoop(mirror_tf, pid_tf(gains, ts))
    if not loop.is_stable():
        return np.full(np.atleast_2d(train_xy).shape[0], np.inf)
    xy = np.atleast_2d(np.asarray(train_xy, dtype=float))
    m = loop.simulate_mirror(timing.delayed(xy))
    return _rms_axes((xy - m)[:, valid_from:])


def _json_float(x):
    x = float(x)
    return x if np.isfinite(x) else None


@dataclass
class PIDResult:
    """Tuned (or fixed) gains with their loop margins and training residual RMS per axis."""

    gains: PIDGains
    margins: dict
    train_rms: list
    tuned: bool
    raw_rms: list = field(default_factory=list)
    optimiser: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready dict (non-finite margins, e.g. an infinite gain margin, become ``None``)."""
        margins = {k: (_json_float(v) if isinstance(v, (float, np.floating)) else v) for k, v in self.margins.items()}
        return {
            **self.gains.to_dict(),
            "tuned": bool(self.tuned),
            "margins": margins,
            "train_rms": [float(v) for v in self.train_rms],
            "raw_rms": [float(v) for v in self.raw_rms],
            "optimiser": self.optimiser,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "PIDResult":
        margins = {k: (float("inf") if v is None and k.startswith("gain_margin") else v) for k, v in d["margins"].items()}
        return cls(
            gains=PIDGains.from_dict(d),
            margins=margins,
            train_rms=list(d.get("train_rms", [])),
            tuned=bool(d.get("tuned", False)),
            raw_rms=list(d.get("raw_rms", [])),
            optimiser=dict(d.get("optimiser", {})),
        )


def evaluate_pid(train_xy, ts, mirror_tf, timing, gains: PIDGains, valid_from: int = 0, tuned=False, optimiser=None):
    """A :class:`PIDResult` for given gains (margins, training RMS); used for fixed gains too."""
    loop = ServoLoop(mirror_tf, pid_tf(gains, ts))
    if not loop.is_stable():
        raise ConfigError(
            f"control.pid: gains kp={gains.kp:g}, ki={gains.ki:g}, kd={gains.kd:g} give an unstable closed loop "
            f"(largest pole radius {loop.max_pole_radius():.4f})"
        )
    xy = np.atleast_2d(np.asarray(train_xy, dtype=float))
    rms = residual_rms(xy, ts, mirror_tf, timing, gains, valid_from)
    return PIDResult(
        gains=gains,
        margins=loop.margins(),
        train_rms=[float(v) for v in rms],
        tuned=tuned,
        raw_rms=[float(v) for v in _rms_axes(xy[:, valid_from:])],
        optimiser=optimiser or {},
    )


def tune_pid(
    train_xy: np.ndarray,
    ts: float,
    mirror_tf,
    timing,
    x0: PIDGains | None = None,
    valid_from: int = 0,
    starts: int = 3,
    maxiter: int = 200,
    max_pole_radius: float = 0.9999,
    min_stability_margin: float = 0.5,
) -> PIDResult:
    """Gains minimising the traditional PID's residual RMS (both axes) on ``train_xy (2, n)``.

    Stability is a hard constraint (penalty above the raw signal's RMS, growing with the
    pole radius). ``min_stability_margin`` adds the usual robustness constraint
    ``min |1 + C G| >= s_min`` (sensitivity peak ``Ms = 1/s_min``; the default 0.5, Ms = 2,
    guarantees a gain margin >= 2 (6 dB) and a phase margin >= 29 deg). ``0`` means
    stability only: the RMS optimum then sits at GM ~ 3 dB, PM ~ 19 deg on PHELIX-like
    signals, a loop no one would run. A coarse log grid (100 gains) ranks starts;
    Nelder-Mead runs from ``x0`` and the ``starts - 1`` best grid points; the best wins.
    """
    from scipy.optimize import minimize

    xy = np.atleast_2d(np.asarray(train_xy, dtype=float))
    x0 = x0 or PIDGains(0.5, 0.05, 0.0)
    ref = timing.delayed(xy)
    target = xy[:, valid_from:]
    raw = float(np.sqrt(np.mean(_rms_axes(target) ** 2)))
    scale = raw if raw > 0 else 1.0
    n_eval = [0]
    bg, ag = tf_coefficients(mirror_tf)

    def gains_of(theta) -> PIDGains:
        kp, ki, kdn = np.exp(np.clip(theta, -30, 10))
        return PIDGains(kp, ki, kdn * ts)

    def objective(theta):
        n_eval[0] += 1
        g = gains_of(theta)
        loop = ServoLoop(mirror_tf, pid_tf(g, ts))
        radius = loop.max_pole_radius()
        if not np.isfinite(radius) or radius >= max_pole_radius:
            return 10.0 * (1.0 + min(radius, 10.0))
        if min_stability_margin > 0.0:
            sm = _stability_margin_grid(g, ts, bg, ag)
            if sm < min_stability_margin:
                return 5.0 + (min_stability_margin - sm)
        m = loop.simulate_mirror(ref)
        r = target - m[:, valid_from:]
        return float(np.sqrt(np.mean(_rms_axes(r) ** 2))) / scale

    # coarse log grid (robust to local minima), then Nelder-Mead from x0 and the best grid points
    grid = [
        (kp, ki, kdn)
        for kp in (0.03, 0.1, 0.3, 1.0, 3.0)
        for ki in (0.01, 0.05, 0.2, 1.0, 4.0)
        for kdn in (1e-3, 0.03, 1.0, 10.0)
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scored = sorted((objective(np.log(g)), g) for g in grid)
        kdn0 = x0.kd / ts if x0.kd > 0 else 1e-2
        start_points = [(max(x0.kp, 1e-6), max(x0.ki, 1e-6), kdn0)] + [g for _, g in scored[: max(int(starts) - 1, 0)]]
        best = None
        runs = []
        for sp in start_points:
            res = minimize(
                objective,
                np.log(np.asarray(sp, dtype=float)),
                method="Nelder-Mead",
                options={"maxiter": int(maxiter), "maxfev": int(maxiter), "xatol": 1e-3, "fatol": 1e-6},
            )
            runs.append({"start": [float(v) for v in sp], "fun": float(res.fun), "nit": int(res.nit)})
            if best is None or res.fun < best.fun:
                best = res
    gains = gains_of(best.x)
    info = {
        "method": "Nelder-Mead on log(kp, ki, kd/Ts)",
        "objective": "residual RMS of both axes / raw RMS",
        "best_objective": float(best.fun),
        "n_evaluations": int(n_eval[0]),
        "runs": runs,
        "max_pole_radius": max_pole_radius,
        "min_stability_margin": min_stability_margin,
        "valid_from": int(valid_from),
    }
    if best.fun >= 5.0:
        raise ConfigError("control.pid.tune: no stable gains found from the starts tried; set control.pid gains")
    return evaluate_pid(xy, ts, mirror_tf, timing, gains, valid_from, tuned=True, optimiser=info)

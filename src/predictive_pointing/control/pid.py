"""The discrete PID of the paper's eq. (1), as a transfer function.

``u[k] = Kp e[k] + Ki sum_{i<=k} e[i] + Kd (e[k] - e[k-1]) / Ts``

``Ki`` is a per-sample gain (it multiplies the plain sum, not ``Ts * sum``) and ``Kd`` is
in seconds (it multiplies the difference quotient), exactly as eq. (1) reads. In ``z``:
``C(z) = Kp + Ki / (1 - z^-1) + (Kd / Ts) (1 - z^-1)``. The loop starts with ``e[-1] = 0``
and an empty sum unless a simulation chooses a steady-state start (see ``closed_loop``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import ConfigError
from .closed_loop import DiscreteTF


@dataclass
class PIDGains:
    """Gains of eq. (1): ``kp`` (dimensionless), ``ki`` (per sample), ``kd`` (seconds)."""

    kp: float
    ki: float
    kd: float = 0.0

    def __post_init__(self):
        for name in ("kp", "ki", "kd"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise ConfigError(f"control.pid.{name}: expected a finite number, got {value}")
            setattr(self, name, value)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PIDGains":
        return cls(kp=d["kp"], ki=d["ki"], kd=d.get("kd", 0.0))


def pid_coefficients(gains: PIDGains, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """``(b, a)`` of eq. (1) in powers of ``z^-1`` (``lfilter`` convention), both length 3.

    ``b = [Kp + Ki + Kd/Ts, -Kp - 2 Kd/Ts, Kd/Ts]``, ``a = [1, -1, 0]``.
    """
    if not (np.isfinite(ts) and ts > 0):
        raise ConfigError(f"ts: expected a positive sample period in seconds, got {ts}")
    kd_n = gains.kd / ts
    b = np.array([gains.kp + gains.ki + kd_n, -gains.kp - 2.0 * kd_n, kd_n])
    a = np.array([1.0, -1.0, 0.0])
    return b, a


def pid_discrete(gains: PIDGains, ts: float) -> DiscreteTF:
    """Eq. (1) as a :class:`~.closed_loop.DiscreteTF` with sample time ``ts`` (no python-control).

    Numerator and denominator are given in powers of ``z`` of equal degree 2
    (``(b0 z^2 + b1 z + b2) / (z^2 - z)``), so ``C`` is proper with feed-through ``b0``.
    """
    b, a = pid_coefficients(gains, ts)
    return DiscreteTF(b, a, float(ts))


def pid_tf(gains: PIDGains, ts: float):
    """:func:`pid_discrete` as a discrete ``control.TransferFunction`` (imports python-control)."""
    return pid_discrete(gains, ts).tf


#: the PID's anti-windup scheme (``actuator.anti_windup``)
ANTI_WINDUP = "clamping"


def servo_steps(ref, m, u, v, k0: int, gains: PIDGains, ts: float, bg, ag, lo: float, hi: float, q: float,
                s: float, anti_windup: bool, reentry_after: int | None):
    """Per-sample PID-mirror loop of one axis from sample ``k0``, the actuator inside it.

    ``m, u, v`` (length n) hold the loop's history before ``k0`` (mirror position, PID output,
    what the mirror was driven with); the loop starts in the steady state of ``ref[0]`` before
    sample 0. The PID is eq. (1) with its integrator explicit,
    ``I[k] = I[k-1] + Ki e[k]``, ``u[k] = Kp e[k] + I[k] + (Kd/Ts)(e[k] - e[k-1])``; the mirror
    is driven with ``v[k] = slew(Q(clip(u[k], lo, hi)))`` (:class:`~.actuator.Actuator`).

    **Anti-windup: clamping (conditional integration).** With ``anti_windup`` the integrator
    does not integrate on a sample where a limit acts and the error would push the command
    further into it. Chosen over back-calculation because it adds no gain to tune (the tuner
    tunes ``kp, ki, kd`` only; back-calculation needs a tracking time constant whose value
    changes the recovery) and the integrator keeps exactly the value it had when the mirror
    reached the limit, so once the disturbance returns the loop leaves saturation at once.

    Returns ``(m, u, v, saturated, k1)`` for samples ``k0 .. k1 - 1``: ``k1 = n``, or with
    ``reentry_after`` the first sample after that many consecutive samples on which no limit
    acted, nothing was clamped and no DAC rounded (the loop is linear there again).
    """
    n = len(ref)
    bg = [float(x) for x in bg] + [0.0] * (3 - len(bg))
    ag = [float(x) for x in ag] + [0.0] * (3 - len(ag))
    if len(bg) > 3 or len(ag) > 3 or bg[0] != 0.0:
        raise ValueError("servo_steps: expects a strictly proper mirror of order <= 2")
    b1, b2, a1, a2 = bg[1], bg[2], ag[1], ag[2]
    kp, ki, kdn = gains.kp, gains.ki, gains.kd / ts
    dc = (b1 + b2) / (1.0 + a1 + a2)  # mirror DC gain
    r0 = float(ref[0])
    ss_u = r0 / dc
    ss = (r0, ss_u, ss_u, 0.0)  # steady state before sample 0: m, u, v, e

    def hist(k):  # m, u, v, e at sample k (< k0)
        if k < 0:
            return ss
        return float(m[k]), float(u[k]), float(v[k]), float(ref[k]) - float(m[k])

    m1, u1, v1, e1 = hist(k0 - 1)
    m2, _u2, v2, e2 = hist(k0 - 2)
    integ = u1 - kp * e1 - kdn * (e1 - e2)  # I[k0 - 1]
    refl = ref[k0:].tolist() if hasattr(ref, "tolist") else list(ref[k0:])
    mo, uo, vo, so = [], [], [], []
    clean, k1 = 0, n
    for i, rk in enumerate(refl):
        mk = b1 * v1 + b2 * v2 - a1 * m1 - a2 * m2
        ek = rk - mk
        pd_ = kp * ek + kdn * (ek - e1)
        ic = integ + ki * ek
        uk = pd_ + ic
        w = lo if uk < lo else (hi if uk > hi else uk)
        limited = w != uk
        if q:
            w = lo + round((w - lo) / q) * q
            w = lo if w < lo else (hi if w > hi else w)
        if w > v1 + s:
            w, limited = v1 + s, True
        elif w < v1 - s:
            w, limited = v1 - s, True
        clamped = False
        if anti_windup and limited and ((uk > w and ki * ek > 0) or (uk < w and ki * ek < 0)):
            ic, clamped = integ, True
            uk = pd_ + ic
            w = lo if uk < lo else (hi if uk > hi else uk)
            if q:
                w = lo + round((w - lo) / q) * q
                w = lo if w < lo else (hi if w > hi else w)
            if w > v1 + s:
                w = v1 + s
            elif w < v1 - s:
                w = v1 - s
        integ = ic
        mo.append(mk)
        uo.append(uk)
        vo.append(w)
        so.append(limited)
        m2, m1, v2, v1, e1 = m1, mk, v1, w, ek
        if reentry_after is not None:
            clean = clean + 1 if (not limited and not clamped and w == uk) else 0
            if clean >= reentry_after:
                k1 = k0 + i + 1
                break
    return np.array(mo), np.array(uo), np.array(vo), np.array(so, dtype=bool), k1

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


def pid_tf(gains: PIDGains, ts: float):
    """Eq. (1) as a discrete ``control.TransferFunction`` with sample time ``ts``.

    Numerator and denominator are given in powers of ``z`` of equal degree 2
    (``(b0 z^2 + b1 z + b2) / (z^2 - z)``), so ``C`` is proper with feed-through ``b0``.
    """
    import control as ct

    b, a = pid_coefficients(gains, ts)
    return ct.tf(b, a, float(ts))

"""The tip-tilt mirror: a second-order mass-spring-damper, ZOH-discretised at the data's Ts.

``G(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)``, ``wn = 2 pi f`` (paper: f = 200 Hz,
zeta = 0.35). DC gain 1: a constant command ``u`` settles the mirror at ``m = u``.

:func:`mirror_discrete` gives ``G(z)`` from ``scipy.signal.cont2discrete`` (what
python-control's ``c2d`` calls) as a :class:`~.closed_loop.DiscreteTF`: the simulation reads
its coefficients without importing python-control. :func:`mirror_tf` is the same system as a
python-control transfer function (figures, margins).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .closed_loop import DiscreteTF


def _check(f_hz: float, zeta: float, ts: float) -> None:
    if not (np.isfinite(f_hz) and f_hz > 0):
        raise ConfigError(f"control.mirror.f_hz: expected a positive frequency, got {f_hz}")
    if not (np.isfinite(zeta) and zeta > 0):
        raise ConfigError(f"control.mirror.zeta: expected a positive damping ratio, got {zeta}")
    if not (np.isfinite(ts) and ts > 0):
        raise ConfigError(f"ts: expected a positive sample period in seconds, got {ts}")


def _continuous_coefficients(f_hz: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` of ``G(s)`` in powers of ``s``."""
    wn = 2.0 * np.pi * float(f_hz)
    return np.array([wn**2]), np.array([1.0, 2.0 * float(zeta) * wn, wn**2])


def mirror_tf_continuous(f_hz: float, zeta: float):
    """The continuous-time mirror ``G(s)`` as a ``control.TransferFunction``."""
    import control as ct

    return ct.tf(*_continuous_coefficients(f_hz, zeta))


def mirror_discrete(f_hz: float, zeta: float, ts: float) -> DiscreteTF:
    """The mirror ``G(z)``: ``G(s)`` discretised by zero-order hold at ``ts`` seconds.

    ``ts`` comes from the data's timestamps (never hard-coded). The result is strictly
    proper (no direct feed-through), so the PID-mirror loop has no algebraic loop.
    ``scipy.signal.cont2discrete(..., method="zoh")`` is what ``control.c2d`` computes it
    with; the coefficients are python-control's to the bit (tested).

    Examples
    --------
    >>> G = mirror_discrete(200.0, 0.35, 0.244e-3)
    >>> b, a = G.num[0][0], G.den[0][0]
    >>> round(float(b.sum() / a.sum()), 12)  # DC gain G(1)
    1.0
    """
    from scipy.signal import cont2discrete

    _check(f_hz, zeta, ts)
    numd, dend, _ = cont2discrete(_continuous_coefficients(f_hz, zeta), float(ts), method="zoh")
    return DiscreteTF(numd[0, :], dend, float(ts))


def mirror_tf(f_hz: float, zeta: float, ts: float):
    """:func:`mirror_discrete` as a python-control ``TransferFunction`` (imports python-control).

    Examples
    --------
    >>> import control as ct
    >>> G = mirror_tf(200.0, 0.35, 0.244e-3)
    >>> round(float(ct.dcgain(G)), 12)
    1.0
    """
    return mirror_discrete(f_hz, zeta, ts).tf


def step_response(f_hz: float, zeta: float, ts: float, duration_s: float = 0.02):
    """Unit-step response of the discretised mirror (for the paper's inset figure).

    Returns ``(t, m)``: times in seconds (``k * ts``) and mirror position for a unit
    command applied at ``t = 0`` (ZOH, so ``m[0] = 0``).
    """
    import control as ct

    G = mirror_tf(f_hz, zeta, ts)
    n = max(int(round(duration_s / ts)) + 1, 2)
    t = np.arange(n) * float(ts)
    resp = ct.step_response(G, T=t)
    return t, np.asarray(resp.outputs, dtype=float).reshape(-1)

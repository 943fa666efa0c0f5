"""The servo: the PID of eq. (1) drives the mirror to follow a reference.

``e[k] = ref[k] - m[k]``, ``u = PID(e)``, ``m = G u``; the residual on the beam is
``r = d - m``. Every controller (traditional, predictive, oracle) is this same loop with a
different reference, so the whole segment is two linear filters of the reference:
``ref -> m = C G / (1 + C G)`` and ``ref -> u = C / (1 + C G)``, applied with
``scipy.signal.lfilter``. :meth:`ServoLoop.simulate_loop` is the explicit per-sample
difference-equation loop that the filters are tested against.

The simulation needs only coefficients: :class:`DiscreteTF` holds a discrete transfer function
as its polynomials, so a simulate job never imports python-control (and the matplotlib it
imports); ``DiscreteTF.tf`` and :meth:`ServoLoop.closed_loop` give python-control objects
for what needs them (figures, margins, state space).

Initial condition (the same for every controller): ``initial="steady"`` (default) starts
the loop in the steady state of a reference that has been constant at ``ref[0]`` forever
(mirror at ``ref[0]``, integrator charged, no error): the beam's absolute position does
not become a start-up step. ``initial="rest"`` starts with every state at zero.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ConfigError

INITIAL_CONDITIONS = ("steady", "rest")


def _leading_trimmed(p) -> np.ndarray:
    """A polynomial as a float array without leading zeros (``[0.]`` if all zero), as
    ``control.TransferFunction`` stores it."""
    p = np.atleast_1d(np.asarray(p, dtype=float))
    if p.ndim != 1:
        raise ValueError(f"expected a 1-D polynomial, got shape {p.shape}")
    nz = np.flatnonzero(p)
    return p[nz[0]:].copy() if nz.size else np.zeros(1)


class DiscreteTF:
    """A discrete SISO transfer function held as its coefficients, without python-control.

    ``num``, ``den`` are polynomials in ``z`` in python-control's nested form (``num[0][0]``,
    leading zeros dropped as ``control.TransferFunction`` drops them) and ``dt`` the sample
    time: all that :func:`tf_coefficients` and the ``lfilter`` paths read. :attr:`tf` is the
    same system as a ``control.TransferFunction`` (same arrays; python-control is imported on
    first use) for frequency responses, margins, state space and block algebra; the arithmetic
    operators go through it (``G * D`` is a python-control object). python-control's functions
    (``ct.ss``, ``ct.feedback``, ...) want :attr:`tf` (:func:`as_transfer_function`).
    """

    def __init__(self, num, den, dt: float):
        self.num = [[_leading_trimmed(num)]]
        self.den = [[_leading_trimmed(den)]]
        if not np.any(self.den[0][0]):
            raise ValueError("DiscreteTF: the denominator is zero")
        self.dt = float(dt)
        self._tf = None

    @property
    def tf(self):
        """This system as a ``control.TransferFunction`` (built once)."""
        if self._tf is None:
            import control as ct

            self._tf = ct.tf(self.num[0][0], self.den[0][0], self.dt)
        return self._tf

    # block algebra: python-control's, on :attr:`tf`
    def __mul__(self, other):
        return self.tf * as_transfer_function(other)

    def __rmul__(self, other):
        return as_transfer_function(other) * self.tf

    def __add__(self, other):
        return self.tf + as_transfer_function(other)

    def __radd__(self, other):
        return as_transfer_function(other) + self.tf

    def __sub__(self, other):
        return self.tf - as_transfer_function(other)

    def __rsub__(self, other):
        return as_transfer_function(other) - self.tf

    def __neg__(self):
        return -self.tf

    def __repr__(self) -> str:
        return f"DiscreteTF(num={self.num[0][0].tolist()}, den={self.den[0][0].tolist()}, dt={self.dt!r})"


def as_transfer_function(sys):
    """``sys`` as a python-control object: ``sys.tf`` for a :class:`DiscreteTF`, else ``sys`` itself."""
    return sys.tf if isinstance(sys, DiscreteTF) else sys


def _polynomials(sys) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` in powers of ``z`` of a SISO system (``DiscreteTF`` or python-control)."""
    return _leading_trimmed(sys.num[0][0]), _leading_trimmed(sys.den[0][0])


def closed_loop_tfs(pid, mirror, dt: float) -> tuple[DiscreteTF, DiscreteTF]:
    """``(ref -> m, ref -> u) = (C G / (1 + C G), C / (1 + C G))`` as :class:`DiscreteTF`.

    The polynomial products and sums are taken in the order python-control's
    ``feedback(C * G, 1)`` and ``feedback(C, G)`` take them (``numpy.polymul`` / ``polyadd``),
    so the coefficients are python-control's to the bit (tested), without importing it.
    """
    nc, dc = _polynomials(pid)
    ng, dg = _polynomials(mirror)
    n_cg, d_cg = np.polymul(nc, ng), np.polymul(dc, dg)  # C G
    t = DiscreteTF(n_cg, np.polyadd(d_cg, n_cg), dt)
    u = DiscreteTF(np.polymul(nc, dg), np.polyadd(np.polymul(dg, dc), np.polymul(ng, nc)), dt)
    return t, u


def tf_coefficients(sys) -> tuple[np.ndarray, np.ndarray]:
    """``(b, a)`` of a discrete SISO transfer function in powers of ``z^-1`` (``lfilter`` form).

    The numerator (powers of ``z``) is left-padded with zeros to the denominator's length:
    ``(b1 z + b2) / (z^2 + a1 z + a2)`` is ``(0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``.
    Forgetting the pad advances the output by one sample (a classic bug). Common trailing
    zeros (a common factor ``z^-1``) are dropped and ``a[0]`` is normalised to 1.
    """
    num = np.atleast_1d(np.asarray(sys.num[0][0], dtype=float))
    den = np.atleast_1d(np.asarray(sys.den[0][0], dtype=float))
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    den = np.trim_zeros(den, "f")
    if num.size > den.size:
        raise ValueError("transfer function is improper (numerator degree > denominator degree)")
    b = np.concatenate([np.zeros(den.size - num.size), num])
    a = den.copy()
    while b.size > 1 and b[-1] == 0.0 and a[-1] == 0.0:
        b, a = b[:-1], a[:-1]
    return b / a[0], a / a[0]


#: points of the half circle on which :func:`roots_outside` counts the phase (a degree-75 polynomial's phase
#: changes by at most 75 x pi over it; 4096 points resolve roots to within ~1e-3 of the circle)
WINDING_POINTS = 4096


def roots_outside(p, radius: float = 1.0, points: int = WINDING_POINTS) -> int:
    """Roots ``z`` with ``|z| >= radius`` of ``p[0] + p[1] z^-1 + ... + p[m] z^-m`` (real coefficients), by the
    argument principle: ``Q(w) = sum_k p_k radius^-k e^{-jwk}`` winds ``-(m - roots inside)`` times round 0
    as ``w`` goes once round the circle, i.e. ``roots outside / 2`` half turns over ``w in [0, pi]`` (real
    coefficients: ``Q`` is conjugate-symmetric). One FFT: some 20 x cheaper than ``np.roots`` for degree 75.
    A root within ~1e-3 of the circle may be counted on either side."""
    c = np.asarray(p, dtype=float)
    nz = np.flatnonzero(c)
    if nz.size == 0 or nz[-1] == 0:  # a constant: no root (trailing zeros are roots at 0, inside)
        return 0
    c = c[: nz[-1] + 1]
    return outside_count(circle_spectrum(c, radius, winding_size(c.size, points)))


def winding_size(size: int, points: int = WINDING_POINTS) -> int:
    """FFT length on which :func:`roots_outside` evaluates a polynomial of ``size`` coefficients."""
    return max(int(points), 4 * int(size)) * 2


def circle_spectrum(c, radius: float, n: int) -> np.ndarray:
    """``Q(w_j) = sum_k c_k radius^-k e^{-j w_j k}`` on ``n // 2 + 1`` points of ``w in [0, pi]`` (an ``rfft``;
    ``c`` of shape ``(..., size)``): products of polynomials are products of their spectra (``n`` >= the
    product's size), which :func:`outside_count` reads."""
    c = np.asarray(c, dtype=float)
    k = np.arange(c.shape[-1], dtype=float)
    return np.fft.rfft(c * float(radius) ** (-k), n=int(n))


def outside_count(q: np.ndarray) -> np.ndarray | int:
    """Roots outside the circle of :func:`circle_spectrum`'s polynomial(s): ``-(phase turn over [0, pi]) / pi``,
    the turn summed from the principal angles of consecutive ratios ``q[j+1] / q[j]`` (what ``unwrap`` sums)."""
    turn = np.sum(np.angle(q[..., 1:] * np.conj(q[..., :-1])), axis=-1)
    out = np.rint(-turn / np.pi).astype(int)
    return int(out) if out.ndim == 0 else out


def _steady_zi(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``lfilter`` state for a unit input held constant forever (needs a stable filter)."""
    from scipy.signal import lfilter_zi

    n = max(a.size, b.size)
    if n == 1:
        return np.zeros(0)
    b = np.concatenate([b, np.zeros(n - b.size)])
    a = np.concatenate([a, np.zeros(n - a.size)])
    return lfilter_zi(b, a)


def _filter(b, a, x2: np.ndarray, initial: str) -> np.ndarray:
    """Apply ``(b, a)`` along the last axis of ``x2 (rows, n)`` from the chosen initial state."""
    from scipy.signal import lfilter

    if initial == "rest" or (a.size == 1 and b.size == 1):
        return lfilter(b, a, x2, axis=-1)
    zi = _steady_zi(b, a)
    return lfilter(b, a, x2, axis=-1, zi=zi[None, :] * x2[:, :1])[0]


class ServoLoop:
    """The PID-mirror loop: ``mirror`` G(z) and ``pid`` C(z), both discrete with the same ``dt``.

    Each is a :class:`DiscreteTF` (``mirror.mirror_discrete``, ``pid.pid_discrete``: no
    python-control needed) or a python-control transfer function.
    """

    def __init__(self, mirror, pid):
        if not np.isclose(float(mirror.dt), float(pid.dt), rtol=1e-12, atol=0.0):
            raise ConfigError(f"ServoLoop: mirror dt={mirror.dt} and PID dt={pid.dt} differ")
        self.mirror = mirror
        self.pid = pid
        self.ts = float(mirror.dt)
        self._T, self._U = closed_loop_tfs(pid, mirror, self.ts)
        self._bm, self._am = tf_coefficients(self._T)
        self._bu, self._au = tf_coefficients(self._U)

    def closed_loop(self):
        """``(ref -> m, ref -> u)`` as python-control transfer functions (``feedback(C G, 1)``, ``feedback(C, G)``)."""
        return self._T.tf, self._U.tf

    @property
    def open_loop(self):
        """The loop transfer function ``C G`` (python-control)."""
        return as_transfer_function(self.pid) * self.mirror

    def poles(self) -> np.ndarray:
        """Closed-loop poles (roots of ``1 + C G``, in ``z``)."""
        return np.roots(self._am) if self._am.size > 1 else np.zeros(0)

    def max_pole_radius(self) -> float:
        p = self.poles()
        return float(np.max(np.abs(p))) if p.size else 0.0

    def settling_samples(self, tol: float = 1e-3, cap: int | None = None) -> int:
        """Samples for the slowest closed-loop mode to decay to ``tol`` (``r^k <= tol``).

        Used as the margin after a reference switch (e.g. the end of a forecaster's
        warm-up) before metrics count. ``cap`` bounds it (e.g. a fraction of the segment).
        """
        r = self.max_pole_radius()
        if r >= 1.0:
            raise ConfigError("ServoLoop: closed loop is unstable, it never settles")
        k = 1 if r <= 0.0 else int(np.ceil(np.log(tol) / np.log(r)))
        k = max(k, 1)
        return min(k, int(cap)) if cap is not None else k

    def is_stable(self) -> bool:
        """All closed-loop poles strictly inside the unit circle."""
        return self.max_pole_radius() < 1.0

    def margins(self) -> dict:
        """Gain / phase margins of the open loop ``C G`` (``control.stability_margins``).

        Keys: ``gain_margin`` (factor; inf if the phase never crosses -180 deg),
        ``gain_margin_db``, ``phase_margin_deg``, ``stability_margin`` (min distance of the
        Nyquist curve to -1), ``crossover_hz`` (gain crossover), ``phase_crossover_hz``,
        ``max_pole_radius``, ``stable``.
        """
        import control as ct

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gm, pm, sm, wpc, wgc, _wms = ct.stability_margins(self.open_loop)
        gm, pm, sm = float(gm), float(pm), float(sm)
        return {
            "gain_margin": gm,
            "gain_margin_db": float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
            "phase_margin_deg": pm,
            "stability_margin": sm,
            "crossover_hz": float(wgc) / (2 * np.pi),
            "phase_crossover_hz": float(wpc) / (2 * np.pi),
            "max_pole_radius": self.max_pole_radius(),
            "stable": self.is_stable(),
        }

    # ---- simulation ------------------------------------------------------------
    def _prepare(self, ref, initial):
        if initial not in INITIAL_CONDITIONS:
            raise ValueError(f"initial: expected one of {INITIAL_CONDITIONS}, got {initial!r}")
        if initial == "steady" and not self.is_stable():
            raise ConfigError("ServoLoop: closed loop is unstable, no steady state to start from")
        ref = np.asarray(ref, dtype=float)
        return ref, ref.reshape(-1, ref.shape[-1])

    def simulate_mirror(self, ref: np.ndarray, initial: str = "steady") -> np.ndarray:
        """Mirror position ``m`` for a reference of shape ``(..., n)`` (one ``lfilter``)."""
        ref, r2 = self._prepare(ref, initial)
        return _filter(self._bm, self._am, r2, initial).reshape(ref.shape)

    def simulate(self, ref: np.ndarray, initial: str = "steady") -> tuple[np.ndarray, np.ndarray]:
        """``(m, u)`` over a whole reference ``(..., n)`` by ``lfilter`` on the closed loop."""
        ref, r2 = self._prepare(ref, initial)
        m = _filter(self._bm, self._am, r2, initial).reshape(ref.shape)
        u = _filter(self._bu, self._au, r2, initial).reshape(ref.shape)
        return m, u

    def simulate_loop(self, ref: np.ndarray, initial: str = "steady") -> tuple[np.ndarray, np.ndarray]:
        """Reference implementation: explicit per-sample loop of the PID and mirror difference equations.

        Slow (pure Python); for tests on short series. ``ref`` has shape ``(n,)`` or ``(rows, n)``.
        """
        import control as ct

        ref, r2 = self._prepare(ref, initial)
        bg, ag = tf_coefficients(self.mirror)
        bc, ac = tf_coefficients(self.pid)
        if bg[0] != 0.0:
            raise ValueError("simulate_loop: mirror has direct feed-through (algebraic loop)")
        if initial == "steady":
            t_m = float(np.real(ct.dcgain(self._T.tf)))
            t_u = float(np.real(ct.dcgain(self._U.tf)))
        m_out = np.empty_like(r2)
        u_out = np.empty_like(r2)
        for row in range(r2.shape[0]):
            r = r2[row]
            if initial == "steady":
                m0, u0 = t_m * r[0], t_u * r[0]
                e0 = r[0] - m0
            else:
                m0 = u0 = e0 = 0.0
            # histories, most recent first: hist[i-1] is the value at k - i
            mh = [m0] * (ag.size - 1)
            uh_g = [u0] * (bg.size - 1)  # mirror input history
            eh = [e0] * (bc.size - 1)
            uh_c = [u0] * (ac.size - 1)  # PID output history
            for k in range(r.size):
                mk = sum(bg[i] * uh_g[i - 1] for i in range(1, bg.size)) - sum(
                    ag[i] * mh[i - 1] for i in range(1, ag.size)
                )
                ek = r[k] - mk
                uk = bc[0] * ek + sum(bc[i] * eh[i - 1] for i in range(1, bc.size)) - sum(
                    ac[i] * uh_c[i - 1] for i in range(1, ac.size)
                )
                m_out[row, k], u_out[row, k] = mk, uk
                if mh:
                    mh = [mk] + mh[:-1]
                if uh_g:
                    uh_g = [uk] + uh_g[:-1]
                if eh:
                    eh = [ek] + eh[:-1]
                if uh_c:
                    uh_c = [uk] + uh_c[:-1]
        return m_out.reshape(ref.shape), u_out.reshape(ref.shape)


def servo_loop(mirror, gains, ts: float | None = None) -> ServoLoop:
    """Convenience: ``ServoLoop(mirror, pid_discrete(gains, mirror.dt))``."""
    from .pid import pid_discrete

    return ServoLoop(mirror, pid_discrete(gains, float(mirror.dt) if ts is None else ts))

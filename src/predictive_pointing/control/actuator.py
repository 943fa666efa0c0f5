"""The mirror's limits: stroke, slew rate and driver resolution, applied to every command.

A real tip-tilt mirror has a mechanical **stroke** (full range, peak to peak, in the signal's
units: the beam motion at the sensor the mirror can cancel), a **slew-rate** limit (the
fastest change of its command, units per millisecond; the driver's bandwidth) and a driver of
finite **resolution** (a ``dac_bits`` DAC spanning the stroke). :class:`Actuator` turns a
commanded ``u`` into what the mirror is really driven with::

    v = Q(clip(u, lo, hi))                   stroke, then the DAC grid (lo + i q, q = stroke / 2^bits)
    v = clip(v, v_prev - s Ts, v_prev + s Ts)  slew rate s (per sample: s Ts)

``lo, hi = centre -+ stroke / 2``; the centre is where the mirror is aligned: the segment's
mean beam position (``actuator.centre: mean``, the alignment a facility does before a shot
series) or its first sample (``start``). Off (``actuator.enabled: false``, the schema's
default) the mirror is ideal, as in the paper.

One place applies it for every controller (:mod:`~predictive_pointing.control.controllers`):
open-loop commands (the feedforwards) pass through :meth:`Actuator.apply`; the PID servos run
:func:`simulate_servo`, the PID-mirror loop with the actuator inside it and the PID's
anti-windup (:mod:`~predictive_pointing.control.pid`). That simulation is the exact
``lfilter`` form wherever nothing saturates and a per-sample loop from the first sample where
something does, back to ``lfilter`` once the loop has left saturation for longer than its
memory; tested against the pure per-sample loop.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..config import schema_default
from ..errors import ConfigError

#: where the stroke is centred (``actuator.centre``)
CENTRES = ("mean", "start")


@dataclass
class Actuator:
    """Stroke (units, peak to peak), slew rate (units per ms), DAC bits; ``None`` / 0: that limit is off.

    ``centre`` is the per-axis centre of the stroke (set per segment by :meth:`centred`);
    ``anti_windup`` switches the PID's conditional integration (clamping) on;
    ``saturation_feedback``: the adaptive controllers leave the refit targets a limit touched
    out of their fits (:func:`touched_targets`, docs/faults.md).
    """

    stroke: float | None = schema_default("actuator.stroke")
    slew_per_ms: float | None = schema_default("actuator.slew_per_ms")
    dac_bits: int = schema_default("actuator.dac_bits")
    anti_windup: bool = schema_default("actuator.anti_windup")
    centre_mode: str = schema_default("actuator.centre")
    centre: np.ndarray | None = None  # (rows,) centre of the stroke per axis; None: 0
    saturation_feedback: bool = schema_default("actuator.saturation_feedback")  # adaptive fits leave out touched targets

    def __post_init__(self):
        if self.stroke is not None:
            self.stroke = float(self.stroke)
            if not (np.isfinite(self.stroke) and self.stroke > 0):
                raise ConfigError(f"actuator.stroke: expected a positive range (signal units, peak to peak) or null, got {self.stroke}")
        if self.slew_per_ms is not None:
            self.slew_per_ms = float(self.slew_per_ms)
            if not (np.isfinite(self.slew_per_ms) and self.slew_per_ms > 0):
                raise ConfigError(f"actuator.slew_per_ms: expected a positive rate (units per ms) or null, got {self.slew_per_ms}")
        if int(self.dac_bits) != self.dac_bits or not 0 <= int(self.dac_bits) <= 32:
            raise ConfigError(f"actuator.dac_bits: expected an integer 0..32 (0: continuous), got {self.dac_bits}")
        self.dac_bits = int(self.dac_bits)
        if self.dac_bits and self.stroke is None:
            raise ConfigError("actuator.dac_bits: a DAC spans the stroke; set actuator.stroke too (or dac_bits: 0)")
        if self.centre_mode not in CENTRES:
            raise ConfigError(f"actuator.centre: expected one of {', '.join(CENTRES)}, got {self.centre_mode!r}")

    @classmethod
    def from_config(cls, cfg: dict) -> "Actuator | None":
        """The config's ``actuator`` section; ``None`` where it is not enabled."""
        sec = cfg.get("actuator") or {}
        if not sec.get("enabled", schema_default("actuator.enabled")):
            return None
        keys = ("stroke", "slew_per_ms", "dac_bits", "anti_windup", "saturation_feedback")
        kw = {k: sec[k] for k in keys if k in sec}
        if "centre" in sec:
            kw["centre_mode"] = sec["centre"]
        return cls(**kw)

    # ---- per segment -------------------------------------------------------------
    def centred(self, xy: np.ndarray) -> "Actuator":
        """This actuator with its stroke centred on the segment ``xy (rows, n)`` (``centre_mode``)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        c = np.nanmean(xy, axis=1) if self.centre_mode == "mean" else xy[:, 0].copy()
        return replace(self, centre=c)

    def axis(self, r: int) -> "Actuator":
        """The actuator of axis ``r`` alone (its centre)."""
        return replace(self, centre=None if self.centre is None else np.atleast_1d(self.centre)[r:r + 1])

    def _centre(self, rows: int) -> np.ndarray:
        if self.centre is None:
            return np.zeros(rows)
        c = np.broadcast_to(np.asarray(self.centre, dtype=float), (rows,))
        return np.array(c)

    def bounds(self, rows: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` per axis (``-inf, inf`` without a stroke)."""
        c = self._centre(rows)
        if self.stroke is None:
            return np.full(rows, -np.inf), np.full(rows, np.inf)
        return c - self.stroke / 2, c + self.stroke / 2

    @property
    def quantum(self) -> float:
        """DAC step ``stroke / 2^bits`` (0: continuous)."""
        return self.stroke / 2.0**self.dac_bits if self.dac_bits else 0.0

    def slew_per_sample(self, ts: float) -> float:
        """Largest command change per sample (inf without a slew limit)."""
        return np.inf if self.slew_per_ms is None else self.slew_per_ms * 1e3 * float(ts)

    @property
    def active(self) -> bool:
        return self.stroke is not None or self.slew_per_ms is not None

    # ---- open-loop commands ------------------------------------------------------
    def apply(self, u: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
        """What the mirror is driven with for the commands ``u (rows, n)``, and where a limit acted.

        Returns ``(v, saturated)``: ``saturated`` is True where the stroke or the slew rate
        changed the command (beyond the DAC's rounding). Vectorised; the slew limit, a
        recursion, runs per sample only where it acts (:func:`_slew_row`).
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        rows = u.shape[0]
        lo, hi = self.bounds(rows)
        v = np.clip(u, lo[:, None], hi[:, None])
        sat = v != u
        q = self.quantum
        if q:
            v = np.clip(lo[:, None] + np.round((v - lo[:, None]) / q) * q, lo[:, None], hi[:, None])
        s = self.slew_per_sample(ts)
        if np.isfinite(s):
            for r in range(rows):
                over = np.nonzero(np.abs(np.diff(v[r])) > s * (1 + 1e-12))[0]
                if over.size:
                    _slew_row(v[r], sat[r], int(over[0]) + 1, s)
        return v, sat

    def violated(self, u: np.ndarray, ts: float) -> np.ndarray:
        """First sample per row where the ideal command ``u (rows, n)`` meets a limit (n: never).

        With a DAC every sample is rounded, so the answer is 0 (no exact linear path).
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        rows, n = u.shape
        if self.quantum:
            return np.zeros(rows, dtype=int)
        lo, hi = self.bounds(rows)
        bad = (u < lo[:, None]) | (u > hi[:, None])
        s = self.slew_per_sample(ts)
        if np.isfinite(s):
            bad[:, 1:] |= np.abs(np.diff(u, axis=1)) > s
        first = np.where(bad.any(axis=1), np.argmax(bad, axis=1), n)
        return first.astype(int)


def _slew_row(v: np.ndarray, sat: np.ndarray, k0: int, s: float) -> None:
    """The slew limit ``|v[k] - v[k-1]| <= s`` on one row in place, from sample ``k0``.

    The recursion ``v[k] = clip(want[k], v[k-1] - s, v[k-1] + s)`` runs per sample only inside
    an episode: once a sample passes unchanged, ``v`` equals the wanted sequence until the next
    sample whose step from its (unchanged) predecessor exceeds ``s``, found vectorised. The same
    floating-point comparisons as the plain per-sample loop (``tests/control/test_actuator.py``).
    """
    want = v.copy()
    n = want.shape[0]
    trig = np.flatnonzero((want[1:] > want[:-1] + s) | (want[1:] < want[:-1] - s)) + 1  # episode starts
    k = k0
    while k < n:
        prev = float(v[k - 1])
        while k < n:
            w = float(want[k])
            if w > prev + s:
                w = prev + s
            elif w < prev - s:
                w = prev - s
            else:  # passes unchanged: v follows want until the next trigger
                k += 1
                break
            v[k], sat[k] = w, True
            prev = w
            k += 1
        i = int(np.searchsorted(trig, k))
        if i >= trig.size:
            break
        k = int(trig[i])


def _servo_kernel():
    """The per-sample loop of :func:`~predictive_pointing.control.pid.servo_steps`, compiled (numba;
    cached on disk): the same operations in the same order, so the same numbers (tested). The mirror
    may be of any strictly proper order (``b[1:]``, ``a[1:]``; padded to 2): the downstream PID's loop
    mirror is the sensor delay times the mirror, ``D G`` (:class:`~.downstream.ResidualPID`)."""
    import numba

    @numba.njit(cache=True, fastmath=False)
    def kernel(ref, m, u, v, k0, kp, ki, kdn, bb, aa, r0, ss_u, lo, hi, q, s, aw, reentry, mo, uo, vo, so):
        n = ref.shape[0]
        nb, na = bb.shape[0], aa.shape[0]
        vh = np.empty(nb)  # v[k-1], v[k-2], ... (most recent first)
        mh = np.empty(na)
        for j in range(nb):
            vh[j] = v[k0 - 1 - j] if k0 - 1 - j >= 0 else ss_u
        for j in range(na):
            mh[j] = m[k0 - 1 - j] if k0 - 1 - j >= 0 else r0
        if k0 >= 1:
            u1, e1 = u[k0 - 1], ref[k0 - 1] - m[k0 - 1]
        else:
            u1, e1 = ss_u, 0.0
        if k0 >= 2:
            e2 = ref[k0 - 2] - m[k0 - 2]
        else:
            e2 = 0.0
        integ = u1 - kp * e1 - kdn * (e1 - e2)
        clean = 0
        k1 = n
        i = 0
        for k in range(k0, n):
            rk = ref[k]
            mk = bb[0] * vh[0]
            for j in range(1, nb):
                mk = mk + bb[j] * vh[j]
            for j in range(na):
                mk = mk - aa[j] * mh[j]
            ek = rk - mk
            pd_ = kp * ek + kdn * (ek - e1)
            ic = integ + ki * ek
            uk = pd_ + ic
            v1 = vh[0]
            w = lo if uk < lo else (hi if uk > hi else uk)
            limited = w != uk
            if q != 0.0:
                w = lo + np.rint((w - lo) / q) * q
                w = lo if w < lo else (hi if w > hi else w)
            if w > v1 + s:
                w = v1 + s
                limited = True
            elif w < v1 - s:
                w = v1 - s
                limited = True
            clamped = False
            if aw and limited and ((uk > w and ki * ek > 0) or (uk < w and ki * ek < 0)):
                ic = integ
                clamped = True
                uk = pd_ + ic
                w = lo if uk < lo else (hi if uk > hi else uk)
                if q != 0.0:
                    w = lo + np.rint((w - lo) / q) * q
                    w = lo if w < lo else (hi if w > hi else w)
                if w > v1 + s:
                    w = v1 + s
                elif w < v1 - s:
                    w = v1 - s
            integ = ic
            mo[i], uo[i], vo[i], so[i] = mk, uk, w, limited
            i += 1
            for j in range(nb - 1, 0, -1):
                vh[j] = vh[j - 1]
            vh[0] = w
            for j in range(na - 1, 0, -1):
                mh[j] = mh[j - 1]
            mh[0] = mk
            e1 = ek
            if reentry >= 0:
                clean = clean + 1 if (not limited and not clamped and w == uk) else 0
                if clean >= reentry:
                    k1 = k + 1
                    break
        return k1

    return kernel


_KERNEL = None


def servo_steps_compiled(ref, m, u, v, k0: int, gains, ts: float, bg, ag, lo: float, hi: float, q: float, s: float,
                         anti_windup: bool, reentry_after: int | None):
    """:func:`~predictive_pointing.control.pid.servo_steps` (same arguments and returns, same numbers),
    compiled: ~5 us -> ~0.05 us a sample, which matters with a DAC (every sample rounded, no linear
    stretch). Any strictly proper mirror order (``pid.servo_steps``: up to 2). Falls back to the
    Python loop where numba is missing."""
    global _KERNEL
    from .pid import servo_steps

    if _KERNEL is None:
        try:
            _KERNEL = _servo_kernel()
        except ImportError:  # pragma: no cover - numba is a dependency
            _KERNEL = False
    if _KERNEL is False:  # pragma: no cover
        return servo_steps(ref, m, u, v, k0, gains, ts, bg, ag, lo, hi, q, s, anti_windup, reentry_after)
    bg = [float(x) for x in bg] + [0.0] * max(0, 3 - len(bg))
    ag = [float(x) for x in ag] + [0.0] * max(0, 3 - len(ag))
    if bg[0] != 0.0 or ag[0] != 1.0:
        raise ValueError("servo_steps: expects a strictly proper mirror, a[0] = 1")
    bb, aa = np.array(bg[1:], dtype=float), np.array(ag[1:], dtype=float)
    kp, ki, kdn = gains.kp, gains.ki, gains.kd / ts
    dc = float(np.sum(bg)) / float(np.sum(ag))
    if len(bg) == 3 and len(ag) == 3:  # the same rounding as pid.servo_steps
        dc = (bg[1] + bg[2]) / (1.0 + ag[1] + ag[2])
    r0 = float(ref[0])
    ref, m, u, v = (np.ascontiguousarray(x, dtype=float) for x in (ref, m, u, v))
    k = int(k0)
    out = [np.empty(len(ref) - k) for _ in range(3)] + [np.empty(len(ref) - k, dtype=np.bool_)]
    k1 = _KERNEL(ref, m, u, v, k, float(kp), float(ki), float(kdn), bb, aa, r0, r0 / dc, float(lo), float(hi),
                 float(q), float(s), bool(anti_windup), -1 if reentry_after is None else int(reentry_after), *out)
    return tuple(x[: k1 - k] for x in out) + (int(k1),)


def simulate_servo(ref: np.ndarray, loop, actuator: Actuator | None, anti_windup: bool | None = None,
                   reentry: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The PID-mirror loop following ``ref (rows, n)`` with the actuator in it.

    Returns ``(m, u, v, saturated)``: mirror position, PID output, what the mirror was driven
    with and where a limit acted. Starts in the steady state of ``ref[:, 0]`` (as
    :class:`~predictive_pointing.control.closed_loop.ServoLoop`). Exact ``lfilter`` until the
    first sample where a limit acts, then the per-sample loop
    (:func:`~predictive_pointing.control.pid.servo_steps`); with ``reentry`` it returns to
    ``lfilter`` (state from the last samples, ``scipy.signal.lfiltic``) once no limit and no
    clamping acted for longer than the loop's order. ``anti_windup`` defaults to the actuator's.
    """
    from scipy.signal import lfilter, lfiltic

    from .closed_loop import tf_coefficients

    servo_steps = servo_steps_compiled
    ref = np.atleast_2d(np.asarray(ref, dtype=float))
    m, u = loop.servo.simulate(ref)
    if actuator is None or not actuator.active:
        return m, u, u.copy(), np.zeros(u.shape, dtype=bool)
    aw = actuator.anti_windup if anti_windup is None else bool(anti_windup)
    rows, n = ref.shape
    v = u.copy()
    sat = np.zeros(u.shape, dtype=bool)
    lo, hi = actuator.bounds(rows)
    q, s = actuator.quantum, actuator.slew_per_sample(loop.ts)
    bg, ag = tf_coefficients(loop.mirror)
    bm, am = loop.servo._bm, loop.servo._am
    bu, au = loop.servo._bu, loop.servo._au
    order = max(am.size, bm.size, au.size, bu.size) + 3
    for r in range(rows):
        act = actuator.axis(r)
        k0 = int(act.violated(u[r:r + 1], loop.ts)[0])
        while k0 < n:
            mr, ur, vr, sr, k1 = servo_steps(ref[r], m[r], u[r], v[r], k0, loop.gains, loop.ts, bg, ag,
                                            float(lo[r]), float(hi[r]), q, s, aw, order if reentry else None)
            m[r, k0:k1], u[r, k0:k1], v[r, k0:k1], sat[r, k0:k1] = mr, ur, vr, sr
            if k1 >= n:
                break
            # back to the closed-loop filters, their state from the last samples (all linear there)
            zm = lfiltic(bm, am, m[r, k1 - 1::-1][: am.size - 1], ref[r, k1 - 1::-1][: bm.size - 1])
            zu = lfiltic(bu, au, u[r, k1 - 1::-1][: au.size - 1], ref[r, k1 - 1::-1][: bu.size - 1])
            m[r, k1:] = lfilter(bm, am, ref[r, k1:], zi=zm)[0]
            u[r, k1:] = lfilter(bu, au, ref[r, k1:], zi=zu)[0]
            v[r, k1:] = u[r, k1:]
            # from k1 - 1 so that the slew check sees the step into k1 (k1 - 1 itself was within every limit)
            k0 = max(k1, k1 - 1 + int(act.violated(u[r:r + 1, k1 - 1:], loop.ts)[0]))
    return m, u, v, sat


# ---- one sample at a time: what a real-time service runs (deploy/runtime.py) -----------------------
#: the relative tolerance :meth:`Actuator.apply` allows a step before its first slew episode (its ``over`` test)
SLEW_ONSET_TOL = 1e-12


def limit_sample(u: float, lo: float, hi: float, q: float) -> tuple[float, bool]:
    """One command through the stroke and the DAC: ``(w, clipped)`` with :meth:`Actuator.apply`'s arithmetic
    (``clip``, then ``lo + round((w - lo) / q) q`` clipped again; round half to even, as ``numpy.round``)."""
    w = lo if u < lo else (hi if u > hi else u)
    clipped = w != u
    if q != 0.0:
        w = lo + float(round((w - lo) / q)) * q
        w = lo if w < lo else (hi if w > hi else w)
    return w, clipped


class ActuatorStep:
    """:meth:`Actuator.apply` one sample at a time: ``step(u) -> (v, saturated)`` per axis, bit for bit
    the numbers ``apply`` gives on the whole series (tests/control/test_actuator.py).

    ``centre (rows,)``: the stroke's centre (None: the actuator's ``centre``; neither: set by
    :meth:`centre_on` before the first sample
    (a service centring on its first valid frame, ``actuator.centre: start``)). The slew limit is
    ``apply``'s: before a row's first step larger than ``s (1 + SLEW_ONSET_TOL)`` every sample
    passes; from there the plain recursion ``v[k] = clip(w, v[k-1] - s, v[k-1] + s)``."""

    def __init__(self, actuator: Actuator, ts: float, rows: int = 2, centre=None):
        self.actuator = actuator
        self.rows = int(rows)
        self.q = float(actuator.quantum)
        self.s = float(actuator.slew_per_sample(ts))
        self.slewed = bool(np.isfinite(self.s))
        if centre is None:
            centre = actuator.centre
        self.fixed = None if centre is None else np.broadcast_to(np.asarray(centre, dtype=float), (self.rows,)).copy()
        self.reset()

    def reset(self) -> None:
        self.prev = [None] * self.rows
        self.slewing = [False] * self.rows
        self.lo = self.hi = None
        if self.fixed is not None:
            self.centre_on(self.fixed)

    def centre_on(self, centre) -> None:
        """Centre the stroke on ``centre (rows,)`` (what :meth:`Actuator.centred` sets)."""
        from dataclasses import replace

        lo, hi = replace(self.actuator, centre=np.asarray(centre, dtype=float)).bounds(self.rows)
        self.lo, self.hi = lo.tolist(), hi.tolist()

    @property
    def centred(self) -> bool:
        return self.lo is not None

    def step(self, u) -> tuple[list, list]:
        """What the mirror is driven with for the commands ``u (rows,)`` of this sample, and where a limit acted."""
        v, sat = [0.0] * self.rows, [False] * self.rows
        s, q = self.s, self.q
        for r in range(self.rows):
            w, limited = limit_sample(float(u[r]), self.lo[r], self.hi[r], q)
            p = self.prev[r]
            if self.slewed and p is not None:
                if not self.slewing[r] and abs(w - p) > s * (1 + SLEW_ONSET_TOL):
                    self.slewing[r] = True
                if self.slewing[r]:
                    if w > p + s:
                        w, limited = p + s, True
                    elif w < p - s:
                        w, limited = p - s, True
            self.prev[r] = w
            v[r], sat[r] = w, limited
        return v, sat


def _servo_mirror(bg, ag) -> tuple[np.ndarray, np.ndarray, float]:
    """``(b[1:], a[1:], dc)`` of a strictly proper mirror padded to order 2, as :func:`servo_steps_compiled` takes it."""
    bg = [float(x) for x in bg] + [0.0] * max(0, 3 - len(bg))
    ag = [float(x) for x in ag] + [0.0] * max(0, 3 - len(ag))
    if bg[0] != 0.0 or ag[0] != 1.0:
        raise ValueError("servo_steps: expects a strictly proper mirror, a[0] = 1")
    dc = float(np.sum(bg)) / float(np.sum(ag))
    if len(bg) == 3 and len(ag) == 3:  # the same rounding as pid.servo_steps
        dc = (bg[1] + bg[2]) / (1.0 + ag[1] + ag[2])
    return np.array(bg[1:], dtype=float), np.array(ag[1:], dtype=float), dc


class ServoStep:
    """One axis of :func:`simulate_servo`'s per-sample loop (the compiled kernel's body, :func:`_servo_kernel`)
    one sample at a time: the PID (gains ``kp, ki, kd``), the actuator (``lo, hi, q, s``) with the
    clamping anti-windup, and the mirror ``(bg, ag)``. :meth:`start` puts it in the steady state of
    the first reference (as ``simulate_servo``); :meth:`step` returns ``(m, u, v, saturated)``. The
    same operations in the same order as the kernel; ``simulate_servo`` runs the exact ``lfilter``
    form where nothing saturates, so the two agree there to rounding (tested)."""

    def __init__(self, kp: float, ki: float, kd: float, ts: float, bg, ag, q: float, s: float, anti_windup: bool):
        bb, aa, self.dc = _servo_mirror(bg, ag)
        self.bb, self.aa = bb.tolist(), aa.tolist()
        self.kp, self.ki, self.kdn = float(kp), float(ki), float(kd) / float(ts)
        self.q, self.s, self.aw = float(q), float(s), bool(anti_windup)
        self.lo, self.hi = -np.inf, np.inf

    def start(self, r0: float, lo: float, hi: float) -> None:
        """Steady state of the reference ``r0`` held forever, the stroke ``lo .. hi``."""
        r0 = float(r0)
        ss_u = r0 / self.dc
        self.lo, self.hi = float(lo), float(hi)
        self.vh = [ss_u] * len(self.bb)
        self.mh = [r0] * len(self.aa)
        self.e1 = 0.0
        self.integ = ss_u - self.kp * 0.0 - self.kdn * (0.0 - 0.0)

    def step(self, rk: float) -> tuple[float, float, float, bool]:
        bb, aa, vh, mh = self.bb, self.aa, self.vh, self.mh
        kp, ki, kdn, lo, hi, q, s = self.kp, self.ki, self.kdn, self.lo, self.hi, self.q, self.s
        mk = bb[0] * vh[0]
        for j in range(1, len(bb)):
            mk = mk + bb[j] * vh[j]
        for j in range(len(aa)):
            mk = mk - aa[j] * mh[j]
        ek = float(rk) - mk
        pd_ = kp * ek + kdn * (ek - self.e1)
        ic = self.integ + ki * ek
        uk = pd_ + ic
        v1 = vh[0]
        w, limited = limit_sample(uk, lo, hi, q)
        if w > v1 + s:
            w, limited = v1 + s, True
        elif w < v1 - s:
            w, limited = v1 - s, True
        if self.aw and limited and ((uk > w and ki * ek > 0) or (uk < w and ki * ek < 0)):
            ic = self.integ
            uk = pd_ + ic
            w, _ = limit_sample(uk, lo, hi, q)
            if w > v1 + s:
                w = v1 + s
            elif w < v1 - s:
                w = v1 - s
        self.integ = ic
        vh.insert(0, w)
        vh.pop()
        mh.insert(0, mk)
        mh.pop()
        self.e1 = ek
        return mk, uk, w, limited

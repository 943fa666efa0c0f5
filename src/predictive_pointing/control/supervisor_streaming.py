"""The supervisor (``supervised``) one sample at a time: what a real-time service runs.

:class:`~predictive_pointing.control.supervisor.Supervisor` decides over a whole segment at
once (sliding powers by cumulative sums, the switching as a search over the whole series).
This is the same decision as a causal state machine: ``step(d[k], u_pid[k], u_learned[k]) -> u[k]``,
given the two candidates' commands at ``k`` (their own per-sample forms compute them). It
keeps the same running sums in the same order (``numpy.cumsum`` is a sequential sum), so
the windowed powers are bit-identical, the same trailing max/min, the same hysteresis, dwell,
holds, guard and crossfade formula (``level + step (i + 1)`` from each segment's start).

Faults, as the batch's faulted path (``simulate_controllers`` with ``loop.valid``) has them:
``step(..., valid=False)`` or a NaN frame is held (the last valid frame replaces it, per axis)
and trips the guard from the sample it is known (``ceil(delay / Ts)`` later, both axes);
``sat_l`` / ``sat_p`` (the candidates' ``Result.extra["saturated"]`` at ``k``) trip it where the
learned command saturated and the PID's did not. After a trip the mirror's state is handed to
the PID bumplessly (``supervisor.transfer``: ``u = u_p - z0`` for the model mirror's order in
samples, ``z0`` the state of ``(1 / A)(u - u_p)``), and the learned candidate waits
``Supervisor.trip_wait`` after the last trip, also one while the PID has the mirror, or
``Supervisor.fault_wait`` after a trip on an invalid frame alone (``fault_hold``, samples: the
configured ``supervisor.fault_hold_ms`` unless given; None: ``trip_wait``); ``ready`` keeps the
latest end of those waits, as the batch's running maximum.

Saturation (``supervisor.saturation_ms`` within ``saturation_window_ms``, as ``Supervisor.fault_trips``):
a ring of the last ``saturation_window`` samples' "learned saturated, PID not" flags and its count;
a trip where the flag is set and the count exceeds ``saturation_allowed``; and where the learned command
saturated while the running energies of the residuals over that window (``Supervisor.harm``, known
``guard_lag`` later) have the learned one's above the PID's.

Cost: one method per sample with the per-axis arithmetic inline (the mirror filters, the running
sums, the trailing max/min), Python floats only, no numpy call on a scalar; the same operations in
the same order as the helper classes, so the output is bit-identical to them and to the batch.

The actuator (``actuator``, an ``Actuator``; ``Supervisor.run`` with ``loop.actuator``): the candidates'
commands given are what it let through, with their flags (``sat_l``, ``sat_p``) for the saturation
trips above; the blend goes through it and so do the transfer's corrections, per axis an
:class:`ActuatedTransfer`: ``Actuator.apply`` on the blend (``ActuatorStep``'s arithmetic), and from
each trip a layer with the deadbeat correction through the limits (``supervisor._Limits``), extended
while they clip it, then the blend limited from the layer's last command until that meets the
command below it, as ``supervisor.transfer`` does over the trips in order (which is causal: a trip
changes only its own and later samples). Bit for bit the batch's commands and ``extra["saturated"]``
(:attr:`sat` after each step; tested with overlapping trips and on the windup scenario). The stroke's
centre: ``centre`` (default the actuator's), else :meth:`centre_on` before the first sample.

Differences, outside normal operation: at the very last sample of a segment the batch compares
``m[n - 1]`` (it has no ``m[n]``), where this compares ``m[n]``; before the first valid frame the
batch holds that (later) frame, this holds the first frame it got.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .actuator import SLEW_ONSET_TOL, limit_sample
from .adaptive_streaming import df2t_filter, df2t_step

from .supervisor import SHADOW, SWITCH, TRIP

_SCHEMA = object()  # a keyword's "the configured default"


class _Window:
    """Running ``sliding_rms`` (about the window mean) of one series, by the batch's cumulative sums."""

    __slots__ = ("w", "c1", "c2", "h1", "h2", "k")

    def __init__(self, window: int):
        self.w = int(window)
        self.c1 = self.c2 = 0.0
        self.h1 = [0.0] * (self.w + 1)  # ring of the cumulative sums of samples k - w .. k
        self.h2 = [0.0] * (self.w + 1)
        self.k = -1

    def push(self, r: float) -> float:
        self.k = k = self.k + 1
        w = self.w
        self.c1 = c1 = self.c1 + r
        self.c2 = c2 = self.c2 + r * r
        i = k % (w + 1)
        self.h1[i], self.h2[i] = c1, c2
        if k >= w:
            j = (k - w) % (w + 1)
            s1, s2 = c1 - self.h1[j], c2 - self.h2[j]
            cnt = float(w)
        else:
            s1, s2 = c1 - 0.0, c2 - 0.0
            cnt = float(k + 1)
        mean = s1 / cnt
        var = s2 / cnt - mean * mean
        if var < 0.0:  # np.maximum(var, 0): a NaN stays NaN
            var = 0.0
        return math.sqrt(var)


class _MaxMin:
    """Trailing max and min over the last ``w`` samples (monotonic deques; exact)."""

    __slots__ = ("w", "k", "hi", "lo")

    def __init__(self, w: int):
        self.w = int(w)
        self.k = -1
        self.hi: deque = deque()  # (sample, value), values decreasing
        self.lo: deque = deque()

    def push(self, v: float) -> tuple[float, float]:
        self.k = k = self.k + 1
        hi, lo = self.hi, self.lo
        while hi and hi[-1][1] <= v:
            hi.pop()
        hi.append((k, v))
        while lo and lo[-1][1] >= v:
            lo.pop()
        lo.append((k, v))
        old = k - self.w
        if hi[0][0] <= old:
            hi.popleft()
        if lo[0][0] <= old:
            lo.popleft()
        return hi[0][1], lo[0][1]


class ActuatedTransfer:
    """One axis of the supervisor's command through the actuator, with the state transfer at each trip:
    ``Supervisor.run``'s ``loop.actuator.apply(blend)`` followed by ``supervisor.transfer``, one sample at a time.

    * the blend through the limits: :class:`~predictive_pointing.control.actuator.ActuatorStep`'s arithmetic
      (``Actuator.apply`` per sample, bit for bit: the stroke, the DAC, the slew limit from the first step
      above ``s (1 + SLEW_ONSET_TOL)``), on the blend alone (``apply`` runs on the whole blend before the
      transfer changes any sample);
    * :meth:`trip` at ``kt`` (before :meth:`step` of that sample) starts a *layer*: the deadbeat correction
      ``u_p[k] - z0`` (``z`` the state of ``(1 / A)(u - u_p)`` of the commands given, as
      ``lfilter(.., u[:kt] - u_p[:kt])``), each correction through ``supervisor._Limits``' arithmetic (the
      slew from the previous command), for ``order`` samples, extended to ``order`` past a clipped one
      (at most ``memory`` samples from the trip); then the blend through the limits from the layer's last
      command until that equals the command below it (the blend's own, or an earlier layer's): ``transfer``'s
      loop over the trips in order, where a later trip's continuation compares with what the earlier trips
      left in the array. The layers run oldest first, each on the value the ones below give.

    ``wb, wa``: ``1 / A`` (``df2t_filter``); ``order``: the model mirror's order (0: no transfer)."""

    __slots__ = ("lo", "hi", "q", "s", "slewed", "wb", "wa", "order", "memory", "base", "slewing", "prev", "z",
                 "layers")

    def __init__(self, lo: float, hi: float, q: float, s: float, wb, wa, order: int, memory: int | None = None):
        from .adaptive import MIRROR_MEMORY

        self.lo, self.hi, self.q, self.s = float(lo), float(hi), float(q), float(s)
        self.slewed = math.isfinite(self.s)
        self.wb, self.wa, self.order = list(wb), list(wa), int(order)
        self.memory = MIRROR_MEMORY if memory is None else int(memory)
        self.reset()

    def reset(self) -> None:
        self.base = None  # the blend's last limited value (Actuator.apply's recursion)
        self.slewing = False  # apply's slew recursion has started (its first step above s (1 + tol))
        self.prev = None  # the last command given
        self.z = [0.0] * (len(self.wb) - 1)  # (1 / A)(u - u_p) of the commands given
        self.layers: list = []  # [kt, stop, z, prev, fixing] per trip still acting, oldest first

    def limit(self, want: float, prev) -> tuple[float, bool]:
        """``supervisor._Limits``: the stroke, the DAC, the slew from ``prev`` (plain recursion)."""
        v, hit = limit_sample(want, self.lo, self.hi, self.q)
        if prev is not None and self.slewed:
            s = self.s
            if v > prev + s:
                v, hit = prev + s, True
            elif v < prev - s:
                v, hit = prev - s, True
        return v, hit

    def trip(self, k: int) -> None:
        """A guard trip at ``k``: the transfer starts on this sample."""
        if self.order > 0:
            self.layers.append([k, k + self.order, list(self.z), self.prev, True])

    def step(self, k: int, blend: float, up: float) -> tuple[float, bool]:
        """``(command, saturated)`` at ``k`` for the blend ``blend`` and the PID's command ``up``."""
        w, hit = limit_sample(blend, self.lo, self.hi, self.q)
        p = self.base
        if self.slewed and p is not None:
            s = self.s
            if not self.slewing and abs(w - p) > s * (1 + SLEW_ONSET_TOL):
                self.slewing = True
            if self.slewing:
                if w > p + s:
                    w, hit = p + s, True
                elif w < p - s:
                    w, hit = p - s, True
        self.base = v = w
        if self.layers:
            keep = []
            for lay in self.layers:
                if lay[4] and k < lay[1]:  # the deadbeat correction
                    x, h = self.limit(up - lay[2][0], lay[3])
                    if h:  # matched only after ``order`` corrected samples in a row within the limits
                        lay[1] = min(max(lay[1], k + 1 + self.order), lay[0] + self.memory)
                    df2t_step(self.wb, self.wa, lay[2], x - up)
                else:  # the blend through the limits from the layer's last command
                    lay[4] = False
                    x, h = self.limit(blend, lay[3])
                    if x == v:  # the command below from here on: the layer ends
                        continue
                lay[3], v, hit = x, x, h
                keep.append(lay)
            self.layers = keep
        df2t_step(self.wb, self.wa, self.z, v - up)
        self.prev = v
        return v, hit


class _Axis:
    """The supervisor's state on one axis (plain attributes: ``StreamingSupervisor.step`` works on them inline)."""

    __slots__ = ("zp", "zl", "zw", "c1p", "c2p", "c1l", "c2l", "h1p", "h2p", "h1l", "h2l", "hip", "lop", "hil", "lol",
                 "past", "c1g", "c2g", "h1g", "h2g", "hig", "log", "g_past", "absmax", "held", "sat", "sat_n",
                 "ep", "el", "hep", "hel", "e_past",
                 "transfer", "ready", "state", "last", "wait", "pending", "level", "target", "count", "flat", "a")

    def __init__(self, sup: "StreamingSupervisor"):
        nz = len(sup.fb) - 1
        self.zp, self.zl, self.zw = [0.0] * nz, [0.0] * nz, [0.0] * nz  # model mirror of u_p, of u_l; (1 / A)(u - u_p)
        w, gw = sup.window + 1, sup.guard_w + 1
        self.c1p = self.c2p = self.c1l = self.c2l = self.c1g = self.c2g = 0.0  # running sums (_Window)
        self.h1p, self.h2p, self.h1l, self.h2l = [0.0] * w, [0.0] * w, [0.0] * w, [0.0] * w  # rings of the sums
        self.h1g, self.h2g = [0.0] * gw, [0.0] * gw
        # trailing max / min (_MaxMin): deques of (sample, value)
        self.hip, self.lop, self.hil, self.lol, self.hig, self.log = (deque() for _ in range(6))
        self.past: deque = deque(maxlen=sup.lag)  # (power_p, power_l, peak_p, peak_l) of samples k - lag + 1 .. k
        self.g_past: deque = deque(maxlen=sup.guard_lag + 1)  # (std, hi, lo, max |d|) of samples k - guard_lag .. k
        self.absmax = 0.0
        self.held = None  # the last valid frame
        self.sat, self.sat_n = [False] * sup.sat_window, 0  # ring of "learned saturated, PID not", its count
        self.ep = self.el = 0.0  # running sums of r_p ** 2, r_l ** 2 (supervisor._energy) and their rings
        self.hep, self.hel = [0.0] * (sup.sat_window + 1), [0.0] * (sup.sat_window + 1)
        self.e_past: deque = deque(maxlen=sup.guard_lag + 1)  # (energy_p, energy_l) of samples k - guard_lag .. k
        self.transfer, self.ready = 0, -(10**18)  # ready: the first sample the last trips' waits allow a return
        self.state, self.last, self.wait, self.pending = 0, -(10**18), 0, None
        self.level, self.target, self.count, self.flat = 0.0, 0.0, 0, True  # the current crossfade segment
        self.a = 0.0


def _per_axis(v, axes: int) -> list:
    """A bool or a per-axis sequence as a list of ``axes`` bools."""
    if isinstance(v, (bool, np.bool_)):
        return [bool(v)] * axes
    if isinstance(v, (tuple, list)) and len(v) == axes:  # the bench runtime's (True, True)
        return [bool(x) for x in v]
    return [bool(x) for x in np.broadcast_to(np.asarray(v, dtype=bool), (axes,))]


class StreamingSupervisor:
    """Per-sample form of ``Supervisor.run`` (module docstring); ``events`` lists the switches."""

    def __init__(self, learned: str, window: int, dwell: int, blend: int, hold: int, guard_hold: int, ratio: float,
                 peaks: bool, guard: float, guard_window: int, lag: int, guard_lag: int, mirror_b, mirror_a,
                 ts: float, axes: int = 2, saturation_allowed: int | None = None,
                 saturation_window: int | None = None, fault_hold=_SCHEMA, actuator=None, centre=None):
        self.learned = str(learned)
        self.window, self.dwell, self.blend, self.hold = int(window), int(dwell), int(blend), int(hold)
        self.guard_hold, self.ratio, self.root = int(guard_hold), float(ratio), float(np.sqrt(float(ratio)))
        self.peaks, self.guard, self.guard_w = bool(peaks), float(guard), int(guard_window)
        self.lag, self.guard_lag = int(lag), int(guard_lag)
        self.mirror = (np.asarray(mirror_b, dtype=float), np.asarray(mirror_a, dtype=float))
        self.ts, self.axes = float(ts), int(axes)
        if saturation_allowed is None or saturation_window is None:  # the configured defaults, in samples
            from ..config import schema_default
            from .supervisor import saturation_samples

            allowed, win = saturation_samples(schema_default("supervisor.saturation_ms"),
                                              schema_default("supervisor.saturation_window_ms"), self.ts)
            saturation_allowed = allowed if saturation_allowed is None else saturation_allowed
            saturation_window = win if saturation_window is None else saturation_window
        self.sat_allowed, self.sat_window = int(saturation_allowed), max(int(saturation_window), 1)
        if fault_hold is _SCHEMA:  # the configured default, in samples (None: as any trip)
            from ..config import schema_default

            ms = schema_default("supervisor.fault_hold_ms")
            fault_hold = None if ms is None else int(round(float(ms) / (self.ts * 1e3)))
        self.fault_hold = None if fault_hold is None else int(fault_hold)
        self.step_a = 1.0 if self.blend <= 0 else 1.0 / self.blend
        from .supervisor import Supervisor

        self.trip_wait = Supervisor.trip_wait(self.dwell, self.hold, self.guard_hold, self.window, self.lag)
        # after a trip on an invalid frame alone (Supervisor._share's ``soft`` trips)
        self.fault_wait = (self.trip_wait if self.fault_hold is None
                           else Supervisor.fault_wait(self.fault_hold, self.window))
        self.order = self.mirror[1].size - 1
        self.fb, self.fa, self.fzi = df2t_filter(*self.mirror)  # model mirror
        self.wb, self.wa, _ = df2t_filter(np.r_[1.0, np.zeros(self.mirror[1].size - 1)], self.mirror[1])  # 1 / A
        self.n3 = len(self.fb) == 3 and len(self.wb) == 3  # a second-order model mirror: its filters inline in step
        self.coef = ((*self.fb, *self.fa[1:], *self.wb, *self.wa[1:]) if self.n3 else (0.0,) * 10)
        self.guard_on = math.isfinite(self.guard)
        # the mirror's limits after the blend (Supervisor.run with loop.actuator; None or inactive: an ideal mirror)
        self.actuator = actuator if actuator is not None and actuator.active else None
        if centre is None and self.actuator is not None:
            centre = self.actuator.centre
        self.centre = None if centre is None else [float(c) for c in np.broadcast_to(np.asarray(centre, dtype=float),
                                                                                     (self.axes,))]
        self.reset()

    @classmethod
    def from_supervisor(cls, sup, loop, axes: int = 2) -> "StreamingSupervisor":
        """From a configured :class:`~predictive_pointing.control.supervisor.Supervisor` and its loop."""
        from .adaptive import target_lag
        from .closed_loop import tf_coefficients

        window, dwell, blend = sup.samples(loop)
        b, a = tf_coefficients(loop.mirror_model)
        allowed, sat_w = sup.saturation_samples(loop)
        act = loop.actuator  # its centre as the batch has it (None: 0, Actuator.bounds)
        centre = None if act is None else (np.zeros(axes) if act.centre is None else act.centre)
        return cls(sup.learned, window, dwell, blend, sup.hold_samples(loop),
                   int(round(sup.guard_hold_ms / (loop.ts * 1e3))), sup.ratio, sup.peaks, sup.guard,
                   max(int(round(sup.guard_window_ms / (loop.ts * 1e3))), 2), sup.decision_lag(loop),
                   target_lag(loop), b, a, loop.ts, axes, allowed, sat_w, sup.fault_hold_samples(loop),
                   actuator=act, centre=centre)

    def centre_on(self, centre) -> None:
        """Centre the actuator's stroke on ``centre (axes,)`` (``Actuator.centred``; a bench centring on its first
        frame, ``actuator.centre: start``); before the first sample, or after :meth:`reset`."""
        if self.actuator is None:
            return
        from dataclasses import replace

        lo, hi = replace(self.actuator, centre=np.asarray(centre, dtype=float)).bounds(self.axes)
        q, s = float(self.actuator.quantum), float(self.actuator.slew_per_sample(self.ts))
        self.limited = [ActuatedTransfer(float(lo[i]), float(hi[i]), q, s, self.wb, self.wa, self.order)
                        for i in range(self.axes)]

    def reset(self) -> None:
        self.k = -1
        self.ax = [_Axis(self) for _ in range(self.axes)]
        #: per axis the actuator after the blend and the transfer (None: an ideal mirror, or not centred yet)
        self.limited = None
        if self.actuator is not None and self.centre is not None:
            self.centre_on(self.centre)
        #: per axis: a limit of the actuator acted on the last command
        self.sat = (False,) * self.axes
        self.events: list[dict] = []
        self.bad: deque = deque([False] * self.guard_lag, maxlen=self.guard_lag + 1)  # frames k - guard_lag .. k invalid

    def step(self, d, u_p, u_l, valid=True, sat_p=None, sat_l=None) -> np.ndarray:
        """The blended command ``u[k]`` (axes,) from ``d[k]`` and the candidates' commands at ``k``.

        ``valid`` (bool or per axis): the frame may be trusted (a NaN frame is not); ``sat_p``,
        ``sat_l`` (bool or per axis, None: no actuator): the candidates' commands at ``k`` saturated.
        """
        self.k = k = self.k + 1
        axes = self.axes
        out = np.empty(axes)
        limited = self.limited
        if self.actuator is not None:
            if limited is None:
                raise ValueError("StreamingSupervisor: the actuator's stroke has no centre; call centre_on(...) before "
                                 "the first sample (or give centre)")
            sat_out = [False] * axes
        peaks, ratio, root, lag, window = self.peaks, self.ratio, self.root, self.lag, self.window
        j = k + 1 - lag
        ok = j >= window - 1
        isfinite = math.isfinite
        xs = list(map(float, d))
        per = None if valid is True else _per_axis(valid, axes)
        if per is None or all(per):
            ok_frame = list(map(isfinite, xs))
        else:
            ok_frame = [v and isfinite(x) for v, x in zip(per, xs)]
        self.bad.append(not all(ok_frame))
        known_bad = self.bad[0]  # frame k - guard_lag, known now
        sl = None if sat_l is None else _per_axis(sat_l, axes)
        sp = None if sat_p is None or sat_l is None else _per_axis(sat_p, axes)
        fb, fa, wb, wa, n3 = self.fb, self.fa, self.wb, self.wa, self.n3
        b0, b1, b2, a1, a2, wb0, wb1, wb2, wa1, wa2 = self.coef
        w, gw, guard, guard_on, guard_from = window, self.guard_w, self.guard, self.guard_on, self.guard_w + self.guard_lag
        w1, gw1 = w + 1, gw + 1
        sat_w, step_a, sqrt, dwell = self.sat_window, self.step_a, math.sqrt, self.dwell
        sat_w1 = sat_w + 1
        for i in range(axes):
            st = self.ax[i]
            if ok_frame[i]:
                st.held = xs[i]
            elif st.held is None:  # nothing valid yet
                st.held = xs[i] if isfinite(xs[i]) else 0.0
            x, up, ul = st.held, float(u_p[i]), float(u_l[i])
            # the candidates' model mirrors and residuals (_DF2T, steady start)
            zp, zl = st.zp, st.zl
            if k == 0:
                zp[:] = [z * up for z in self.fzi]
                zl[:] = [z * ul for z in self.fzi]
            if n3:
                y = zp[0] + b0 * up
                zp[0] = zp[1] + up * b1 - y * a1
                zp[1] = up * b2 - y * a2
                r_p = x - y
                y = zl[0] + b0 * ul
                zl[0] = zl[1] + ul * b1 - y * a1
                zl[1] = ul * b2 - y * a2
                r_l = x - y
            else:
                r_p = x - df2t_step(fb, fa, zp, up)
                r_l = x - df2t_step(fb, fa, zl, ul)
            # windowed powers (_Window, both series share the window and the sample count)
            st.c1p = c1p = st.c1p + r_p
            st.c2p = c2p = st.c2p + r_p * r_p
            st.c1l = c1l = st.c1l + r_l
            st.c2l = c2l = st.c2l + r_l * r_l
            h1p, h2p, h1l, h2l = st.h1p, st.h2p, st.h1l, st.h2l
            ih = k % w1
            h1p[ih], h2p[ih], h1l[ih], h2l[ih] = c1p, c2p, c1l, c2l
            if k >= w:
                jh = (k - w) % w1
                s1p, s2p, s1l, s2l = c1p - h1p[jh], c2p - h2p[jh], c1l - h1l[jh], c2l - h2l[jh]
                cnt = float(w)
            else:
                s1p, s2p, s1l, s2l = c1p - 0.0, c2p - 0.0, c1l - 0.0, c2l - 0.0
                cnt = float(k + 1)
            mean = s1p / cnt
            var = s2p / cnt - mean * mean
            if var < 0.0:  # np.maximum(var, 0): a NaN stays NaN
                var = 0.0
            s_p = sqrt(var)
            mean = s1l / cnt
            var = s2l / cnt - mean * mean
            if var < 0.0:
                var = 0.0
            s_l = sqrt(var)
            if peaks:  # trailing max / min of the residuals (_MaxMin)
                old = k - w
                hi, lo = st.hip, st.lop
                while hi and hi[-1][1] <= r_p:
                    hi.pop()
                hi.append((k, r_p))
                while lo and lo[-1][1] >= r_p:
                    lo.pop()
                lo.append((k, r_p))
                if hi[0][0] <= old:
                    hi.popleft()
                if lo[0][0] <= old:
                    lo.popleft()
                pkp = hi[0][1] - lo[0][1]
                hi, lo = st.hil, st.lol
                while hi and hi[-1][1] <= r_l:
                    hi.pop()
                hi.append((k, r_l))
                while lo and lo[-1][1] >= r_l:
                    lo.pop()
                lo.append((k, r_l))
                if hi[0][0] <= old:
                    hi.popleft()
                if lo[0][0] <= old:
                    lo.popleft()
                st.past.append((s_p * s_p, s_l * s_l, pkp, hi[0][1] - lo[0][1]))
            else:
                st.past.append((s_p * s_p, s_l * s_l, 0.0, 0.0))
            # the guard: the learned command's model mirror position at k + 1 vs the recent signal range
            trip, dep = False, 0.0
            if guard_on:
                absmax = st.absmax
                if abs(x) > absmax:  # max(absmax, |x|)
                    st.absmax = absmax = abs(x)
                st.c1g = c1 = st.c1g + x
                st.c2g = c2 = st.c2g + x * x
                h1, h2 = st.h1g, st.h2g
                ih = k % gw1
                h1[ih], h2[ih] = c1, c2
                if k >= gw:
                    jh = (k - gw) % gw1
                    s1, s2 = c1 - h1[jh], c2 - h2[jh]
                    cnt = float(gw)
                else:
                    s1, s2 = c1 - 0.0, c2 - 0.0
                    cnt = float(k + 1)
                mean = s1 / cnt
                var = s2 / cnt - mean * mean
                if var < 0.0:
                    var = 0.0
                old = k - gw
                hi, lo = st.hig, st.log
                while hi and hi[-1][1] <= x:
                    hi.pop()
                hi.append((k, x))
                while lo and lo[-1][1] >= x:
                    lo.pop()
                lo.append((k, x))
                if hi[0][0] <= old:
                    hi.popleft()
                if lo[0][0] <= old:
                    lo.popleft()
                st.g_past.append((sqrt(var), hi[0][1], lo[0][1], absmax))
                if k >= guard_from:
                    std, ghi, glo, gmax = st.g_past[0]
                    nxt = zl[0] if zl else 0.0  # next output of the strictly proper model mirror
                    dev = max(max(nxt - ghi, glo - nxt), 0.0)
                    dep = dev / max(std, 1e-12 * (gmax + 1e-300))
                    trip = dep > guard
            # the residuals' energies over the saturation window (Supervisor.harm), known guard_lag later
            st.ep = ep = st.ep + r_p * r_p
            st.el = el = st.el + r_l * r_l
            hep, hel = st.hep, st.hel
            ih = k % sat_w1
            hep[ih], hel[ih] = ep, el
            if k >= sat_w:
                jh = (k - sat_w) % sat_w1
                st.e_past.append((ep - hep[jh], el - hel[jh]))
            else:
                st.e_past.append((ep, el))
            # persistent saturation of the learned command where the PID's is not; harmful saturation
            if sl is not None and sl[i] and k >= self.guard_lag:
                e_p, e_l = st.e_past[0]
                if e_l > e_p:
                    trip = True
            if sl is not None or st.sat_n:
                now = sl is not None and sl[i] and (sp is None or not sp[i])
                ring, js = st.sat, k % sat_w
                st.sat_n += now - ring[js]
                ring[js] = now
                if now and st.sat_n > self.sat_allowed:
                    trip = True
            if trip:
                wait = self.trip_wait
            elif known_bad:  # an invalid frame alone
                trip, wait = True, self.fault_wait
            if trip and k + wait > st.ready:
                st.ready = k + wait
            p_p, p_l, q_p, q_l = st.past[0]  # sample j (j < 0: not ok anyway)
            want_l = ok and p_l * ratio < p_p
            want_p = ok and p_p * ratio < p_l
            if peaks:
                want_l = want_l and q_l * root < q_p
                want_p = want_p or (ok and q_p * ratio < q_l)
            if st.pending is not None or (want_l if st.state == 0 else trip or (want_p and k >= st.last + dwell)):
                self._decide(st, i, k, want_l, want_p, trip, dep, p_p, p_l, wait if trip else 0)  # may change
            # the learned share: a ramp from the segment's start level (a trip, and the start: 0)
            if st.flat:
                a = 0.0
            elif st.target >= st.level:
                a = min(st.level + step_a * (st.count + 1), st.target)
            else:
                a = max(st.level - step_a * (st.count + 1), st.target)
            st.count += 1
            st.a = a
            u = (1.0 - a) * up + a * ul
            if limited is not None:  # the blend through the actuator, the transfer's commands too
                out[i], sat_out[i] = limited[i].step(k, u, up)
                continue
            zw = st.zw
            if st.transfer > 0:  # the deadbeat hand-over of the mirror's state (supervisor.transfer)
                u = up - zw[0]
                st.transfer -= 1
            e = u - up
            if n3:
                y = zw[0] + wb0 * e
                zw[0] = zw[1] + e * wb1 - y * wa1
                zw[1] = e * wb2 - y * wa2
            else:
                df2t_step(wb, wa, zw, e)
            out[i] = u
        if limited is not None:
            self.sat = tuple(sat_out)
        return out

    def _event(self, st: _Axis, i: int, k: int, to: str, kind: str, p_p: float, p_l: float, dep: float) -> None:
        st.level, st.count = st.a, 0  # a new crossfade segment starts at k from the level reached
        st.target, st.flat = (0.0 if to == SHADOW else 1.0), kind == TRIP
        if kind == TRIP:
            if self.limited is not None:
                self.limited[i].trip(k)
            else:
                st.transfer = self.order
        self.events.append({"sample": k, "time_s": k * self.ts, "event": kind, "axis": "xy"[i] if i < 2 else i,
                            "from": self.learned if to == SHADOW else SHADOW, "to": to, "power_traditional": p_p,
                            "power_learned": p_l, "departure": dep if kind == TRIP else math.nan})

    def _decide(self, st: _Axis, i, k, want_l, want_p, trip, dep, p_p, p_l, wait=0) -> None:
        """``Supervisor._share``'s search, one sample at a time (a decision at ``k`` acts at ``k + 1``)."""
        if st.pending is not None and st.pending[0] == SWITCH:  # to the learned one, decided at k - 1
            _, pp, pl = st.pending
            st.pending, st.state = None, 1
            self._event(st, i, k, self.learned, SWITCH, pp, pl, dep)
        if st.state == 1:
            if trip:
                st.state, st.last, st.wait, st.pending = 0, k, wait, None
                self._event(st, i, k, SHADOW, TRIP, p_p, p_l, dep)
            elif st.pending is not None:  # the windowed fallback decided at k - 1
                _, pp, pl = st.pending
                st.state, st.last, st.wait, st.pending = 0, k - 1, max(self.dwell, self.hold), None
                self._event(st, i, k, SHADOW, SWITCH, pp, pl, dep)
            elif k >= st.last + self.dwell and want_p:
                st.pending = ("fallback", p_p, p_l)
                return
        if st.state == 0 and k >= st.last + st.wait and k >= st.ready and want_l:
            st.pending, st.last = (SWITCH, p_p, p_l), k

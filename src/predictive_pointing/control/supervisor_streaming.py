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
``Supervisor.trip_wait`` after the last trip, also one while the PID has the mirror.

Differences, outside normal operation: at the very last sample of a segment the batch compares
``m[n - 1]`` (it has no ``m[n]``), where this compares ``m[n]``; before the first valid frame the
batch holds that (later) frame, this holds the first frame it got. Not covered: an actuator after
the blend (the transfer's commands are not limited here).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .adaptive_streaming import _DF2T
from .supervisor import SHADOW, SWITCH, TRIP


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


class _Axis:
    """The supervisor's state on one axis."""

    def __init__(self, sup: "StreamingSupervisor"):
        m = sup.mirror
        self.g_p, self.g_l = _DF2T(*m), _DF2T(*m)
        self.pw_p, self.pw_l = _Window(sup.window), _Window(sup.window)
        self.pk_p, self.pk_l = (_MaxMin(sup.window), _MaxMin(sup.window)) if sup.peaks else (None, None)
        self.past: deque = deque(maxlen=sup.lag)  # (power_p, power_l, peak_p, peak_l) of samples k - lag + 1 .. k
        self.g_std, self.g_range = _Window(sup.guard_w), _MaxMin(sup.guard_w)
        self.g_past: deque = deque(maxlen=sup.guard_lag + 1)  # (std, hi, lo, max |d|) of samples k - guard_lag .. k
        self.absmax = 0.0
        self.held = None  # the last valid frame
        self.w = _DF2T(np.r_[1.0, np.zeros(sup.mirror[1].size - 1)], sup.mirror[1])  # (1 / A)(u - u_p), zero start
        self.transfer, self.last_trip = 0, -(10**18)
        self.state, self.last, self.wait, self.pending = 0, -(10**18), 0, None
        self.level, self.target, self.count, self.flat = 0.0, 0.0, 0, True  # the current crossfade segment
        self.a = 0.0


class StreamingSupervisor:
    """Per-sample form of ``Supervisor.run`` (module docstring); ``events`` lists the switches."""

    def __init__(self, learned: str, window: int, dwell: int, blend: int, hold: int, guard_hold: int, ratio: float,
                 peaks: bool, guard: float, guard_window: int, lag: int, guard_lag: int, mirror_b, mirror_a,
                 ts: float, axes: int = 2):
        self.learned = str(learned)
        self.window, self.dwell, self.blend, self.hold = int(window), int(dwell), int(blend), int(hold)
        self.guard_hold, self.ratio, self.root = int(guard_hold), float(ratio), float(np.sqrt(float(ratio)))
        self.peaks, self.guard, self.guard_w = bool(peaks), float(guard), int(guard_window)
        self.lag, self.guard_lag = int(lag), int(guard_lag)
        self.mirror = (np.asarray(mirror_b, dtype=float), np.asarray(mirror_a, dtype=float))
        self.ts, self.axes = float(ts), int(axes)
        self.step_a = 1.0 if self.blend <= 0 else 1.0 / self.blend
        from .supervisor import Supervisor

        self.trip_wait = Supervisor.trip_wait(self.dwell, self.hold, self.guard_hold, self.window, self.lag)
        self.order = self.mirror[1].size - 1
        self.reset()

    @classmethod
    def from_supervisor(cls, sup, loop, axes: int = 2) -> "StreamingSupervisor":
        """From a configured :class:`~predictive_pointing.control.supervisor.Supervisor` and its loop."""
        from .adaptive import target_lag
        from .closed_loop import tf_coefficients

        window, dwell, blend = sup.samples(loop)
        b, a = tf_coefficients(loop.mirror_model)
        return cls(sup.learned, window, dwell, blend, sup.hold_samples(loop),
                   int(round(sup.guard_hold_ms / (loop.ts * 1e3))), sup.ratio, sup.peaks, sup.guard,
                   max(int(round(sup.guard_window_ms / (loop.ts * 1e3))), 2), sup.decision_lag(loop),
                   target_lag(loop), b, a, loop.ts, axes)

    def reset(self) -> None:
        self.k = -1
        self.ax = [_Axis(self) for _ in range(self.axes)]
        self.events: list[dict] = []
        self.bad: deque = deque([False] * self.guard_lag, maxlen=self.guard_lag + 1)  # frames k - guard_lag .. k invalid

    def step(self, d, u_p, u_l, valid=True, sat_p=None, sat_l=None) -> np.ndarray:
        """The blended command ``u[k]`` (axes,) from ``d[k]`` and the candidates' commands at ``k``.

        ``valid`` (bool or per axis): the frame may be trusted (a NaN frame is not); ``sat_p``,
        ``sat_l`` (bool or per axis, None: no actuator): the candidates' commands at ``k`` saturated.
        """
        self.k = k = self.k + 1
        out = np.empty(self.axes)
        peaks, ratio, root, lag, window = self.peaks, self.ratio, self.root, self.lag, self.window
        j = k + 1 - lag
        ok = j >= window - 1
        d = np.asarray(d, dtype=float)
        ok_frame = np.broadcast_to(np.asarray(valid, dtype=bool), (self.axes,)) & np.isfinite(d)
        self.bad.append(not bool(ok_frame.all()))
        known_bad = self.bad[0]  # frame k - guard_lag, known now
        for i, st in enumerate(self.ax):
            if ok_frame[i]:
                st.held = float(d[i])
            elif st.held is None:  # nothing valid yet
                st.held = float(d[i]) if math.isfinite(float(d[i])) else 0.0
            x, up, ul = st.held, float(u_p[i]), float(u_l[i])
            if k == 0:
                st.g_p.start(up)
                st.g_l.start(ul)
            r_p = x - st.g_p.step(up)
            r_l = x - st.g_l.step(ul)
            s_p, s_l = st.pw_p.push(r_p), st.pw_l.push(r_l)
            if peaks:
                hp, lp = st.pk_p.push(r_p)
                hl, ll = st.pk_l.push(r_l)
                st.past.append((s_p * s_p, s_l * s_l, hp - lp, hl - ll))
            else:
                st.past.append((s_p * s_p, s_l * s_l, 0.0, 0.0))
            trip, dep = self._trip(st, x, k)
            if sat_l is not None and bool(np.broadcast_to(sat_l, (self.axes,))[i]):
                trip = trip or sat_p is None or not bool(np.broadcast_to(sat_p, (self.axes,))[i])
            trip = trip or known_bad
            if trip:
                st.last_trip = k
            p_p, p_l, q_p, q_l = st.past[0]  # sample j (j < 0: not ok anyway)
            want_l = ok and p_l * ratio < p_p
            want_p = ok and p_p * ratio < p_l
            if peaks:
                want_l = want_l and q_l * root < q_p
                want_p = want_p or (ok and q_p * ratio < q_l)
            if st.pending is not None or st.state == 1 or want_l:
                self._decide(st, i, k, want_l, want_p, trip, dep, p_p, p_l)
            a = self._share(st)
            u = (1.0 - a) * up + a * ul
            if st.transfer > 0:  # the deadbeat hand-over of the mirror's state (supervisor.transfer)
                u = up - st.w.z[0]
                st.transfer -= 1
            st.w.step(u - up)
            out[i] = u
        return out

    def _trip(self, st: _Axis, x: float, k: int) -> tuple[bool, float]:
        """The guard at ``k``: the learned command's model mirror position at ``k + 1`` vs the recent range."""
        st.absmax = max(st.absmax, abs(x))
        std = st.g_std.push(x)
        hi, lo = st.g_range.push(x)
        st.g_past.append((std, hi, lo, st.absmax))
        if not math.isfinite(self.guard) or k < self.guard_w + self.guard_lag:
            return False, 0.0
        std, hi, lo, absmax = st.g_past[0]
        nxt = st.g_l.next_output
        dev = max(max(nxt - hi, lo - nxt), 0.0)
        dep = dev / max(std, 1e-12 * (absmax + 1e-300))
        return dep > self.guard, dep

    def _event(self, st: _Axis, i: int, k: int, to: str, kind: str, p_p: float, p_l: float, dep: float) -> None:
        st.level, st.count = st.a, 0  # a new crossfade segment starts at k from the level reached
        st.target, st.flat = (0.0 if to == SHADOW else 1.0), kind == TRIP
        if kind == TRIP:
            st.transfer = self.order
        self.events.append({"sample": k, "time_s": k * self.ts, "event": kind, "axis": "xy"[i] if i < 2 else i,
                            "from": self.learned if to == SHADOW else SHADOW, "to": to, "power_traditional": p_p,
                            "power_learned": p_l, "departure": dep if kind == TRIP else math.nan})

    def _decide(self, st: _Axis, i, k, want_l, want_p, trip, dep, p_p, p_l) -> None:
        """``Supervisor._share``'s search, one sample at a time (a decision at ``k`` acts at ``k + 1``)."""
        if st.pending is not None and st.pending[0] == SWITCH:  # to the learned one, decided at k - 1
            _, pp, pl = st.pending
            st.pending, st.state = None, 1
            self._event(st, i, k, self.learned, SWITCH, pp, pl, dep)
        if st.state == 1:
            if trip:
                st.state, st.last, st.wait, st.pending = 0, k, self.trip_wait, None
                self._event(st, i, k, SHADOW, TRIP, p_p, p_l, dep)
            elif st.pending is not None:  # the windowed fallback decided at k - 1
                _, pp, pl = st.pending
                st.state, st.last, st.wait, st.pending = 0, k - 1, max(self.dwell, self.hold), None
                self._event(st, i, k, SHADOW, SWITCH, pp, pl, dep)
            elif k >= st.last + self.dwell and want_p:
                st.pending = ("fallback", p_p, p_l)
                return
        if st.state == 0 and k >= st.last + st.wait and k - st.last_trip >= self.trip_wait and want_l:
            st.pending, st.last = (SWITCH, p_p, p_l), k

    def _share(self, st: _Axis) -> float:
        """The learned share at ``k``: a ramp from the segment's start level (a trip, and the start: 0)."""
        if st.flat:
            a = 0.0
        elif st.target >= st.level:
            a = min(st.level + self.step_a * (st.count + 1), st.target)
        else:
            a = max(st.level - self.step_a * (st.count + 1), st.target)
        st.count += 1
        st.a = a
        return a

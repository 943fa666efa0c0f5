"""A supervisor that never loses (for long) to the traditional PID (``supervised``).

It runs the traditional PID in shadow beside one learned controller (config
``supervisor.learned``, default ``feedforward_adaptive``) and hands the mirror, per axis,
to whichever would have left the smaller residual recently:

* each candidate's residual ``r_c = d - G_model u_c`` is computable only once ``d`` is
  measured: the decision at ``k`` uses ``r_c[j]`` for ``j <= k - ceil(delay / Ts)`` and takes
  effect at ``k + 1``;
* power = variance about the window mean over the last ``window_ms`` of those samples
  (the metrics' RMS is about the mean, so a constant offset never decides);
* hysteresis: switch to the other candidate only when its power times ``ratio`` is below the
  active one's, and not within ``dwell_ms`` of the previous switch; after a fallback to the
  PID, not within ``fallback_hold_ms`` (a line whose amplitude wanders makes a failing
  learned controller look better for a moment, and each return costs a detection window:
  measured with a static feedforward on a 400 Hz line, a 1 s hold halves the loss after
  the onset);
* bumpless transfer: the command is ``u = (1 - a) u_pid + a u_learned``, with the learned
  share ``a`` moving at most ``Ts / blend_ms`` per sample, so a switch adds at most
  ``|u_learned - u_pid| Ts / blend_ms`` to any one-sample change of ``u``.

* peaks (``peaks: true``): the windowed comparison also compares the residuals' window
  peak-to-valley: the learned controller takes over only if its power *and* its peak are
  lower (power x ``ratio``, peak x ``sqrt(ratio)``), and the PID takes back when either is
  worse by the full ``ratio`` (a PID window peak only ``sqrt(ratio)`` below the learned one's
  handed the mirror back twice a minute on the twin, and each return exposes the PID's larger
  residual: supervised P2V gain 0.234 / 0.235 vs 0.170 / 0.151 on twin minutes seg033 / seg055, x);
  a controller that is good on average but bursts does not win.
* guard (issue 18: a burst of a few samples is over before any window reacts): on every
  sample ``k``, the position the learned command would bring the mirror to at ``k + 1``
  (model mirror, strictly proper: it depends on the commands up to ``k``) is compared with
  the range the measured signal has covered recently (over ``guard_window_ms`` of samples
  measured by ``k``); if it leaves that range by more than ``guard`` x the signal's recent
  standard deviation, the mirror goes to the PID on that same sample (no crossfade: the
  learned command is the fault) and stays there at least ``guard_hold_ms``. In beam units,
  not command units (the mirror's inverse makes commands differ by several signal stds in
  normal operation), and against the signal's own range, not the PID's command (after a
  step the PID lags legitimately: handing over to it then would kick the beam).
* faults (:meth:`Supervisor.fault_trips`; docs/faults.md): an invalid frame (``loop.valid``)
  trips the guard from the sample it is known (``ceil(delay / Ts)`` after it), and so does the
  learned command where the actuator saturated it and not the PID's (``Result.extra
  ["saturated"]``) for more than ``saturation_ms`` within ``saturation_window_ms``: a brief
  touch of a limit is tolerated (the candidates' ``Result.command`` is what the actuator let
  through, so the windows still compare the mirrors the commands really gave and judge its cost),
  a candidate that stays on a limit (windup, a runaway) is not; nor one whose saturated command
  comes with a measured residual energy over that window above the PID's (a step past
  the stroke that both meet: :meth:`Supervisor.harm`).
* a trip hands over the mirror's *state* too (:func:`transfer`): the PID's command plus the
  deadbeat correction of the state the learned commands left in the model mirror, for the
  mirror's order in samples, so from the second sample after the trip the mirror is where the
  PID's is (not ringing beside it for ~10 ms; where the actuator clips a corrected command the
  transfer goes on until ``order`` of them in a row are within the limits); a trip while the PID
  has the mirror restarts the wait, and the learned candidate takes over again only ``trip_wait``
  after the last trip (the holds, and a comparison window that starts after it).
* the return after a fault (``fault_hold_ms``): a trip on an invalid frame *alone* (no departure,
  no saturation: the candidate did nothing wrong, the frame was bad) waits only
  :meth:`Supervisor.fault_wait`: ``fault_hold_ms`` (default 0) and a comparison window of valid
  frames, i.e. one that starts after the last invalid frame; then the usual evidence (power x
  ``ratio`` and peak below the PID's over that window) hands the mirror back, crossfaded. A
  fault costs the supervisor the samples before it can know of it (a beam step reaches both
  candidates' residuals ``ceil(delay / Ts) + 1`` samples before the trip acts on the mirror);
  on the PID for the rest of a long fault window it could never win them back, the candidate's
  much lower residual does (docs/faults.md, Measured). ``null``: the wait of any trip.

It starts on the PID. Events: one row per switch (``sample`` = first sample of the new
target, ``time_s``, ``event`` = ``switch`` or ``guard trip``, ``axis``, ``from``, ``to``, both
window powers at the decision, ``departure`` = the trip's departure in recent stds);
``extra["active"]`` is the learned share ``a`` per sample and axis.
"""

from __future__ import annotations

import numpy as np

from ..config import schema_default
from ..errors import ConfigError
from .adaptive import sliding_rms, target_lag
from .controllers import Controller, Loop, Result, TraditionalPID

SHADOW = "traditional"
SWITCH, TRIP = "switch", "guard trip"


class Supervisor(Controller):
    """Traditional PID in shadow vs one learned controller, switched per axis (module docstring)."""

    lti = False
    #: sensor faults (control/faults.py): a frame the controllers may not trust trips the guard; the
    #: blended command goes through the actuator
    fault_aware = True

    def __init__(self, learned: str, window_ms: float, ratio: float, dwell_ms: float, blend_ms: float,
                 fallback_hold_ms: float, name: str = "supervised",
                 guard: float = schema_default("supervisor.guard"),
                 guard_window_ms: float = schema_default("supervisor.guard_window_ms"),
                 guard_hold_ms: float = schema_default("supervisor.guard_hold_ms"),
                 peaks: bool = schema_default("supervisor.peaks"),
                 saturation_ms: float = schema_default("supervisor.saturation_ms"),
                 saturation_window_ms: float = schema_default("supervisor.saturation_window_ms"),
                 fault_hold_ms: float | None = schema_default("supervisor.fault_hold_ms")):
        if learned == SHADOW:
            raise ConfigError(f"supervisor.learned: expected a learned controller, not {SHADOW!r}")
        for key, value, ok in (("window_ms", window_ms, window_ms > 0), ("ratio", ratio, ratio >= 1),
                               ("dwell_ms", dwell_ms, dwell_ms >= 0), ("blend_ms", blend_ms, blend_ms >= 0),
                               ("fallback_hold_ms", fallback_hold_ms, fallback_hold_ms >= 0),
                               ("guard", guard, guard > 0 or guard == np.inf),
                               ("guard_window_ms", guard_window_ms, guard_window_ms > 0),
                               ("guard_hold_ms", guard_hold_ms, guard_hold_ms >= 0),
                               ("saturation_ms", saturation_ms, saturation_ms >= 0),
                               ("saturation_window_ms", saturation_window_ms, saturation_window_ms > 0),
                               ("fault_hold_ms", 0.0 if fault_hold_ms is None else fault_hold_ms,
                                fault_hold_ms is None or fault_hold_ms >= 0)):
            if key == "guard" and value == np.inf:
                continue
            if not (np.isfinite(value) and ok):
                raise ConfigError(f"supervisor.{key}: invalid value {value!r}")
        self.learned = str(learned)
        self.window_ms, self.ratio = float(window_ms), float(ratio)
        self.dwell_ms, self.blend_ms = float(dwell_ms), float(blend_ms)
        self.fallback_hold_ms = float(fallback_hold_ms)
        self.guard, self.guard_window_ms, self.guard_hold_ms = float(guard), float(guard_window_ms), float(guard_hold_ms)
        self.peaks = bool(peaks)
        self.saturation_ms, self.saturation_window_ms = float(saturation_ms), float(saturation_window_ms)
        self.fault_hold_ms = None if fault_hold_ms is None else float(fault_hold_ms)
        self.name = name
        self.requires = (SHADOW, self.learned)

    def decision_lag(self, loop: Loop) -> int:
        """The share at ``k`` uses residuals up to ``k - decision_lag``."""
        return target_lag(loop) + 1

    def lag(self, loop):
        # the command mixes the PID's (lag floor(delay/Ts)) and the learned one's (larger)
        return min(TraditionalPID().lag(loop), self.decision_lag(loop))

    def check_lag(self, loop: Loop) -> None:
        """Its own decisions must wait for measured data; the PID it mixes in keeps its own contract."""
        if self.decision_lag(loop) < target_lag(loop) + 1:  # pragma: no cover - by construction
            raise ConfigError(f"controller {self.name!r}: decisions would use unmeasured residuals")

    @classmethod
    def from_config(cls, cfg: dict, **overrides) -> "Supervisor":
        """From the loaded config's ``supervisor`` section; ``overrides`` replace single settings (keyword names)."""
        s = cfg["supervisor"]
        kw = dict(learned=s["learned"], window_ms=float(s["window_ms"]), ratio=float(s["ratio"]),
                  dwell_ms=float(s["dwell_ms"]), blend_ms=float(s["blend_ms"]),
                  fallback_hold_ms=float(s["fallback_hold_ms"]), guard=float(s["guard"]),
                  guard_window_ms=float(s["guard_window_ms"]), guard_hold_ms=float(s["guard_hold_ms"]),
                  peaks=bool(s["peaks"]), saturation_ms=float(s["saturation_ms"]),
                  saturation_window_ms=float(s["saturation_window_ms"]),
                  fault_hold_ms=None if s["fault_hold_ms"] is None else float(s["fault_hold_ms"]))
        return cls(**{**kw, **overrides})

    def samples(self, loop: Loop) -> tuple[int, int, int]:
        """``(window, dwell, blend)`` in samples."""
        ts_ms = loop.ts * 1e3
        return (max(int(round(self.window_ms / ts_ms)), 2), int(round(self.dwell_ms / ts_ms)),
                int(round(self.blend_ms / ts_ms)))

    def saturation_samples(self, loop: Loop) -> tuple[int, int]:
        """``(allowed, window)``: saturated samples tolerated within the trailing window, in samples."""
        return saturation_samples(self.saturation_ms, self.saturation_window_ms, loop.ts)

    def hold_samples(self, loop: Loop) -> int:
        """Minimum stay on the PID after a fallback from the learned controller, in samples."""
        return int(round(self.fallback_hold_ms / (loop.ts * 1e3)))

    def fault_hold_samples(self, loop: Loop) -> int | None:
        """``fault_hold_ms`` in samples (None: a trip on an invalid frame waits as any trip)."""
        return None if self.fault_hold_ms is None else int(round(self.fault_hold_ms / (loop.ts * 1e3)))

    def run(self, xy, loop, done) -> Result:
        import pandas as pd

        from .feedforward import mirror_filter

        for c in self.requires:
            if c not in done:
                raise ConfigError(f"controller {self.name!r} requires {c!r}, which has not run")
        xy = np.asarray(xy, dtype=float)
        n = xy.shape[1]
        u_p = done[SHADOW].command
        u_l = done[self.learned].command
        # residuals each candidate leaves, as the supervisor can know them (model mirror)
        r_p = xy - mirror_filter(u_p, loop.mirror_model)
        r_l = xy - mirror_filter(u_l, loop.mirror_model)
        window, dwell, blend = self.samples(loop)
        pw_p = sliding_rms(r_p, window) ** 2
        pw_l = sliding_rms(r_l, window) ** 2
        pk_p = pk_l = None
        if self.peaks:
            pk_p, pk_l = sliding_p2v(r_p, window), sliding_p2v(r_l, window)
        lag = self.decision_lag(loop)
        trips, departure = self.trips(xy, xy - r_l, loop)
        trips = trips | self.saturation_trips(done, loop, xy.shape, r_p, r_l)
        invalid = self.invalid_trips(loop, xy.shape)
        soft = invalid & ~trips  # an invalid frame alone: the candidate did nothing wrong
        trips = trips | invalid
        share = np.zeros((xy.shape[0], n))
        rows = []
        gh = int(round(self.guard_hold_ms / (loop.ts * 1e3)))
        trip_at = []
        for ax in range(xy.shape[0]):
            a, events = self._share(pw_p[ax], pw_l[ax], n, lag, window, dwell, blend, self.hold_samples(loop),
                                    None if pk_p is None else pk_p[ax], None if pk_l is None else pk_l[ax],
                                    trips[ax], gh, soft[ax], self.fault_hold_samples(loop))
            share[ax] = a
            trip_at.append([k for k, *_, kind in events if kind == TRIP])
            for k, to, pp, pl, kind in events:
                rows.append({"sample": k, "time_s": k * loop.ts, "event": kind, "axis": "xy"[ax] if ax < 2 else ax,
                             "from": self.learned if to == SHADOW else SHADOW, "to": to,
                             "power_traditional": pp, "power_learned": pl,
                             "departure": float(departure[ax, k]) if kind == TRIP else np.nan})
        u = (1.0 - share) * u_p + share * u_l
        events = pd.DataFrame(rows, columns=["sample", "time_s", "event", "axis", "from", "to",
                                             "power_traditional", "power_learned", "departure"])
        extra = {"active": share}
        blended, sat = u, None
        if loop.actuator is not None:  # the candidates' commands are within the limits; the blend's slew may not be
            u, sat = loop.actuator.apply(u, loop.ts)
        if any(trip_at):
            u, sat = transfer(u, u_p, blended, trip_at, loop, sat)
        if sat is not None:
            extra["saturated"] = sat.astype(float)
        return Result(command=u, mirror=mirror_filter(u, loop.mirror), events=events, extra=extra)

    def fault_trips(self, done, loop: Loop, shape, r_p=None, r_l=None) -> np.ndarray:
        """``(axes, n)`` bool: samples where a fault, not the learned command's departure, trips the guard.

        * an invalid frame ``j`` (``loop.valid`` False: the camera's flag or the detector's
          verdict) from the sample it is known, ``j + ceil(delay / Ts)``, on both axes;
        * the learned candidate's command saturated at ``k`` (its ``Result.extra["saturated"]``:
          stroke or slew, as the actuator applied it) where the PID's did not, *persistently*: on
          more than ``saturation_ms`` of the samples of the trailing ``saturation_window_ms``
          (``k`` included). A brief touch the candidate recovers from is no failure (the windows
          compare the realised commands, so whatever it costs still counts there); a candidate that
          stays on a limit (windup, a runaway) is handed over. ``saturation_ms: 0`` trips on every
          such sample;
        * the learned command saturated at ``k`` (the PID's too or not) while its realised
          residual ``r_l`` (``r_p``, ``r_l``: the model mirrors of the applied commands) has
          carried more than the PID's energy over the trailing ``saturation_window_ms``
          of the samples measured by ``k`` (up to ``k - ceil(delay / Ts)``): saturation that harms
          (a step past the stroke that both meet, where the candidate's limited mirror does worse),
          handed over on the sample, not a comparison window and a dwell later. Mean square, not
          variance: a limit leaves an offset.
        """
        return self.invalid_trips(loop, shape) | self.saturation_trips(done, loop, shape, r_p, r_l)

    @staticmethod
    def invalid_trips(loop: Loop, shape) -> np.ndarray:
        """``(axes, n)`` bool: an invalid frame ``j`` (either axis) is known at ``j + ceil(delay / Ts)``."""
        n = shape[1]
        fault = np.zeros(shape, dtype=bool)
        if loop.valid is not None and not np.all(loop.valid):
            lag_v = target_lag(loop)
            known_bad = np.zeros(shape, dtype=bool)
            if lag_v < n:  # (a series shorter than the lag knows of no frame yet)
                known_bad[:, lag_v:] = ~np.asarray(loop.valid, dtype=bool)[:, : n - lag_v]
            fault |= known_bad.any(axis=0, keepdims=True)
        return fault

    def saturation_trips(self, done, loop: Loop, shape, r_p=None, r_l=None) -> np.ndarray:
        """``(axes, n)`` bool: the saturation rules of :meth:`fault_trips`."""
        fault = np.zeros(shape, dtype=bool)
        sat_l = done[self.learned].extra.get("saturated")
        if sat_l is not None:
            sat_p = done[SHADOW].extra.get("saturated")
            sat = np.asarray(sat_l) > 0 if sat_p is None else (np.asarray(sat_l) > 0) & ~(np.asarray(sat_p) > 0)
            allowed, w = self.saturation_samples(loop)
            count = np.cumsum(sat, axis=-1, dtype=np.int64)
            count[:, w:] -= count[:, :-w].copy()  # saturated samples in k - w + 1 .. k
            fault |= sat & (count > allowed)
            if r_p is not None and r_l is not None:
                fault |= (np.asarray(sat_l) > 0) & self.harm(r_p, r_l, w, target_lag(loop))
        return fault

    def harm(self, r_p, r_l, window: int, lag: int) -> np.ndarray:
        """``(axes, n)`` bool: at ``k`` the learned residual's energy over the ``window`` samples up to
        ``k - lag`` (fewer at the start; none before ``lag``) exceeds the PID's."""
        e_p, e_l = (_energy(np.asarray(r, dtype=float), window) for r in (r_p, r_l))
        out = np.zeros(e_p.shape, dtype=bool)
        n = e_p.shape[1]
        if n > lag:
            out[:, lag:] = e_l[:, : n - lag] > e_p[:, : n - lag]
        return out

    def trips(self, xy, m_l, loop: Loop) -> tuple[np.ndarray, np.ndarray]:
        """``(trip (axes, n) bool, departure (axes, n))``: at ``k``, how far the learned command's
        model mirror position ``m_l[k + 1]`` (known at ``k``) lies outside the range of the signal
        measured over the last ``guard_window_ms`` (samples up to ``k - ceil(delay / Ts)``), in
        units of that window's std; trip where above ``guard``."""
        n = xy.shape[1]
        if not np.isfinite(self.guard):
            return np.zeros(xy.shape, dtype=bool), np.zeros(xy.shape)
        from scipy.ndimage import maximum_filter1d, minimum_filter1d

        w = max(int(round(self.guard_window_ms / (loop.ts * 1e3))), 2)
        lag = target_lag(loop)
        origin = (w - 1) // 2  # trailing windows
        stats = (sliding_rms(xy, w), maximum_filter1d(xy, w, axis=-1, mode="nearest", origin=origin),
                 minimum_filter1d(xy, w, axis=-1, mode="nearest", origin=origin),
                 np.maximum.accumulate(np.abs(xy), axis=-1))
        lz = min(lag, n)  # a series shorter than the lag has measured nothing yet
        std, hi, lo, amax = (np.concatenate([np.zeros((xy.shape[0], lz)), a[:, : n - lz]], axis=1) for a in stats)
        nxt = np.empty_like(xy)  # m_l[k + 1] at k
        nxt[:, :-1] = m_l[:, 1:]
        nxt[:, -1] = m_l[:, -1]
        out = np.maximum(np.maximum(nxt - hi, lo - nxt), 0.0)
        floor = 1e-12 * (amax + 1e-300)  # of the signal measured so far (causal)
        looks = np.zeros(xy.shape, dtype=bool)
        looks[:, min(n, w + lag):] = True  # no guard before a full window is measured (there std = max = 0)
        with np.errstate(over="ignore", divide="ignore"):  # a signal flat at 0 for a whole window: inf stds, a trip
            dep = np.divide(out, np.maximum(std, floor), out=np.zeros_like(out), where=looks)
        return dep > self.guard, dep

    @staticmethod
    def trip_wait(dwell: int, hold: int, guard_hold: int, window: int, lag: int) -> int:
        """Samples after a trip before the learned candidate may take the mirror again: the dwell, the
        holds, and long enough that the window its comparison uses starts after the trip sample (a
        decision at ``k`` compares the residuals ``k + 2 - lag - window .. k + 1 - lag``)."""
        return max(int(dwell), int(hold), int(guard_hold), int(window) + int(lag) - 1)

    @staticmethod
    def fault_wait(fault_hold: int, window: int) -> int:
        """Samples after a trip on an invalid frame alone (known ``ceil(delay / Ts)`` after it) before the
        learned candidate may take the mirror again: ``fault_hold``, and long enough that the window its
        comparison uses (residuals ``k + 1 - ceil(delay / Ts) - window .. k - ceil(delay / Ts)``) starts
        after that frame."""
        return max(int(fault_hold), int(window))

    def _share(self, pw_p, pw_l, n, lag, window, dwell, blend, hold, pk_p=None, pk_l=None, trip=None, guard_hold=0,
               soft=None, fault_hold=None):
        """Learned share ``a (n,)`` and the switches ``(sample, to, power_pid, power_learned, kind)`` of one axis.

        ``soft`` (n,) bool: trips on an invalid frame alone; with ``fault_hold`` (samples, not None)
        they wait :meth:`fault_wait`, the others ``trip_wait``."""
        # the decision at k takes effect at k + 1, so it may see residuals up to j = k + 1 - lag
        ks = np.arange(n)
        j = ks + 1 - lag
        ok = j >= window - 1  # a full window of measured residuals
        jj = np.clip(j, 0, None)
        p_p, p_l = pw_p[jj], pw_l[jj]
        want_l = ok & (p_l * self.ratio < p_p)
        want_p = ok & (p_p * self.ratio < p_l)
        if pk_p is not None:
            q_p, q_l = pk_p[jj], pk_l[jj]
            root = float(np.sqrt(self.ratio))
            want_l &= q_l * root < q_p
            want_p |= ok & (q_p * self.ratio < q_l)
        if trip is None:
            trip = np.zeros(n, dtype=bool)
        # after a trip (also one while the PID has the mirror) the learned candidate waits trip_wait samples:
        # the guard's hold, and a comparison window that starts after the trip
        trip_wait = self.trip_wait(dwell, hold, guard_hold, window, lag)
        waits = np.full(n, trip_wait, dtype=np.int64)
        if soft is not None and fault_hold is not None:
            waits[np.asarray(soft, dtype=bool)] = self.fault_wait(fault_hold, window)
        if trip.any():
            ready = np.maximum.accumulate(np.where(trip, ks + waits, -(10**18)))  # the latest wait of the trips so far
            want_l = want_l & (ks >= ready)
        state, last, k, wait = 0, -(10**18), 0, 0
        switches = []
        while k < n - 1:
            if state == 0:
                start = max(k, last + wait)
                if start >= n - 1:
                    break
                hits = np.flatnonzero(want_l[start : n - 1])
                if hits.size == 0:
                    break
                k = start + int(hits[0])
                state, last = 1, k
                switches.append((k + 1, self.learned, float(p_p[k]), float(p_l[k]), SWITCH))
                k += 1
                continue
            start = max(k, last + dwell)
            hw = np.flatnonzero(want_p[start : n - 1]) if start < n - 1 else np.empty(0, dtype=int)
            kw = start + int(hw[0]) + 1 if hw.size else n  # effect of a windowed fallback
            ht = np.flatnonzero(trip[k:n])
            kt = k + int(ht[0]) if ht.size else n  # a guard trip acts on its own sample
            if kw >= n and kt >= n:
                break
            state = 0
            if kt <= kw:
                last, wait = kt, int(waits[kt])
                switches.append((kt, SHADOW, float(p_p[kt]), float(p_l[kt]), TRIP))
                k = kt
            else:
                last, wait = kw - 1, max(dwell, hold)
                switches.append((kw, SHADOW, float(p_p[kw - 1]), float(p_l[kw - 1]), SWITCH))
                k = kw
        a = np.zeros(n)
        step = 1.0 if blend <= 0 else 1.0 / blend
        level, pos = 0.0, 0
        bounds = [s for s, *_ in switches] + [n]
        targets = [0.0] + [0.0 if to == SHADOW else 1.0 for _, to, *_ in switches]
        kinds = [SWITCH] + [kind for *_, kind in switches]
        for i, end in enumerate(bounds):
            seg = np.arange(end - pos)
            tgt = targets[i]
            if i == 0 or kinds[i] == TRIP:
                vals = np.zeros(end - pos)  # starts on the PID; a guard trip hands over at once
            elif tgt >= level:
                vals = np.minimum(level + step * (seg + 1), tgt)
            else:
                vals = np.maximum(level - step * (seg + 1), tgt)
            a[pos:end] = vals
            if end > pos:
                level = float(vals[-1])
            pos = end
        return a, switches


def saturation_samples(saturation_ms: float, saturation_window_ms: float, ts: float) -> tuple[int, int]:
    """``(allowed, window)`` in samples of ``ts``: saturated samples tolerated within the trailing window."""
    ts_ms = ts * 1e3
    return int(round(saturation_ms / ts_ms)), max(int(round(saturation_window_ms / ts_ms)), 1)


def transfer(u, u_p, blended, trip_at, loop: Loop, sat=None):
    """``(u, sat)`` with the mirror handed to the PID bumplessly at every guard trip.

    A trip switches the command to the PID's at once; the mirror, a dynamic system, would still
    carry the state the learned commands gave it and ring for a few ms beside where the PID's
    own mirror is. Here the command on ``order`` samples from the trip on is the PID's plus the
    deadbeat correction of that state difference: with ``w = (1 / A) (u - u_p)`` (``A`` the
    model mirror's denominator; its last ``order`` values are the state of ``G_model`` driven by
    ``u - u_p``), ``u[k] = u_p[k] - z0[k]``, the value that makes ``w[k] = 0``; after ``order``
    such samples the state difference is zero and the mirror is where the PID's is (exactly
    with an exact model), so only the one sample after the trip still differs. With an actuator
    each corrected command passes its limits (stroke, DAC, slew from the previous one); a limited
    one prolongs the transfer (at most ``MIRROR_MEMORY`` samples), and the commands after it are
    limited again from the new last one. ``blended`` is the blend before the actuator.
    """
    from scipy.signal import lfilter

    from .adaptive import MIRROR_MEMORY
    from .closed_loop import tf_coefficients

    _, am = tf_coefficients(loop.mirror_model)
    order = am.size - 1
    if order == 0:
        return u, sat
    bw = np.zeros(am.size)
    bw[0] = 1.0
    u = np.array(u, dtype=float)
    sat = None if sat is None else np.array(sat, dtype=bool)
    act, n = loop.actuator, u.shape[1]
    for r, ks in enumerate(trip_at):
        lim = None if act is None else _Limits(act.axis(r), loop.ts)
        for kt in ks:
            z = lfilter(bw, am, u[r, :kt] - u_p[r, :kt], zi=np.zeros(order))[1]
            k, stop = kt, kt + order
            prev = float(u[r, kt - 1]) if kt > 0 else None
            while k < min(stop, n):
                want = u_p[r, k] - z[0]
                v, hit = (want, False) if lim is None else lim(want, prev)
                u[r, k] = v
                if sat is not None:
                    sat[r, k] = hit
                if hit:  # the state is matched only after ``order`` corrected samples in a row within the limits
                    stop = min(max(stop, k + 1 + order), kt + MIRROR_MEMORY)
                z = lfilter(bw, am, [v - u_p[r, k]], zi=z)[1]
                prev, k = v, k + 1
            if lim is not None:  # what the limits make of the later commands from the new last one
                while k < n:
                    v, hit = lim(float(blended[r, k]), prev)
                    if v == u[r, k]:
                        break
                    u[r, k], sat[r, k], prev, k = v, hit, v, k + 1
    return u, sat


class _Limits:
    """One axis of :meth:`Actuator.apply` per sample: ``(v, limited)`` for ``want`` after ``prev``."""

    def __init__(self, act, ts: float):
        lo, hi = act.bounds(1)
        self.lo, self.hi, self.q, self.s = float(lo[0]), float(hi[0]), act.quantum, act.slew_per_sample(ts)

    def __call__(self, want: float, prev: float | None) -> tuple[float, bool]:
        v = min(max(want, self.lo), self.hi)
        hit = v != want
        if self.q:
            v = min(max(self.lo + round((v - self.lo) / self.q) * self.q, self.lo), self.hi)
        if prev is not None and np.isfinite(self.s):
            if v > prev + self.s:
                v, hit = prev + self.s, True
            elif v < prev - self.s:
                v, hit = prev - self.s, True
        return v, hit


def _energy(r: np.ndarray, window: int) -> np.ndarray:
    """Sum of ``r ** 2`` over the last ``window`` samples (trailing; shorter at the start), per row: the
    cumulative sum's difference, as the per-sample form keeps it."""
    c = np.cumsum(r * r, axis=-1)
    out = c.copy()
    out[:, window:] = c[:, window:] - c[:, :-window]
    return out


def sliding_p2v(r: np.ndarray, window: int) -> np.ndarray:
    """Peak-to-valley over the last ``window`` samples (trailing, causal; shorter at the start), per row."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    r = np.asarray(r, dtype=float)
    origin = (window - 1) // 2  # trailing window: output k covers k - window + 1 .. k
    hi = maximum_filter1d(r, window, axis=-1, mode="nearest", origin=origin)
    lo = minimum_filter1d(r, window, axis=-1, mode="nearest", origin=origin)
    return hi - lo


def _register():
    from .registry import register

    @register("supervised")
    def _supervised(cfg, art, loop):
        return Supervisor.from_config(cfg)


_register()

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

It starts on the PID. Events: one row per switch (``sample`` = first sample of the new
target, ``time_s``, ``axis``, ``from``, ``to``, both window powers at the decision);
``extra["active"]`` is the learned share ``a`` per sample and axis.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .adaptive import sliding_rms, target_lag
from .controllers import Controller, Loop, Result, TraditionalPID

SHADOW = "traditional"


class Supervisor(Controller):
    """Traditional PID in shadow vs one learned controller, switched per axis (module docstring)."""

    lti = False

    def __init__(self, learned: str, window_ms: float, ratio: float, dwell_ms: float, blend_ms: float,
                 fallback_hold_ms: float, name: str = "supervised"):
        if learned == SHADOW:
            raise ConfigError(f"supervisor.learned: expected a learned controller, not {SHADOW!r}")
        for key, value, ok in (("window_ms", window_ms, window_ms > 0), ("ratio", ratio, ratio >= 1),
                               ("dwell_ms", dwell_ms, dwell_ms >= 0), ("blend_ms", blend_ms, blend_ms >= 0),
                               ("fallback_hold_ms", fallback_hold_ms, fallback_hold_ms >= 0)):
            if not (np.isfinite(value) and ok):
                raise ConfigError(f"supervisor.{key}: invalid value {value!r}")
        self.learned = str(learned)
        self.window_ms, self.ratio = float(window_ms), float(ratio)
        self.dwell_ms, self.blend_ms = float(dwell_ms), float(blend_ms)
        self.fallback_hold_ms = float(fallback_hold_ms)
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

    def samples(self, loop: Loop) -> tuple[int, int, int]:
        """``(window, dwell, blend)`` in samples."""
        ts_ms = loop.ts * 1e3
        return (max(int(round(self.window_ms / ts_ms)), 2), int(round(self.dwell_ms / ts_ms)),
                int(round(self.blend_ms / ts_ms)))

    def hold_samples(self, loop: Loop) -> int:
        """Minimum stay on the PID after a fallback from the learned controller, in samples."""
        return int(round(self.fallback_hold_ms / (loop.ts * 1e3)))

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
        lag = self.decision_lag(loop)
        share = np.zeros((xy.shape[0], n))
        rows = []
        for ax in range(xy.shape[0]):
            a, events = self._share(pw_p[ax], pw_l[ax], n, lag, window, dwell, blend, self.hold_samples(loop))
            share[ax] = a
            for k, to, pp, pl in events:
                rows.append({"sample": k, "time_s": k * loop.ts, "event": "switch", "axis": "xy"[ax] if ax < 2 else ax,
                             "from": self.learned if to == SHADOW else SHADOW, "to": to,
                             "power_traditional": pp, "power_learned": pl})
        u = (1.0 - share) * u_p + share * u_l
        events = pd.DataFrame(rows, columns=["sample", "time_s", "event", "axis", "from", "to",
                                             "power_traditional", "power_learned"])
        return Result(command=u, mirror=mirror_filter(u, loop.mirror), events=events, extra={"active": share})

    def _share(self, pw_p, pw_l, n, lag, window, dwell, blend, hold):
        """Learned share ``a (n,)`` and the switches ``(sample, to, power_pid, power_learned)`` of one axis."""
        # the decision at k takes effect at k + 1, so it may see residuals up to j = k + 1 - lag
        ks = np.arange(n)
        j = ks + 1 - lag
        ok = j >= window - 1  # a full window of measured residuals
        jj = np.clip(j, 0, None)
        p_p, p_l = pw_p[jj], pw_l[jj]
        want_l = ok & (p_l * self.ratio < p_p)
        want_p = ok & (p_p * self.ratio < p_l)
        state, last, k = 0, -(10**18), 0
        switches = []
        while k < n - 1:
            cand = want_l if state == 0 else want_p
            wait = max(dwell, hold) if (state == 0 and switches) else dwell  # after a fallback: hold
            start = max(k, last + wait)
            if start >= n - 1:
                break
            hits = np.flatnonzero(cand[start : n - 1])
            if hits.size == 0:
                break
            k = start + int(hits[0])
            state = 1 - state
            last = k
            switches.append((k + 1, SHADOW if state == 0 else self.learned, float(p_p[k]), float(p_l[k])))
            k += 1
        a = np.zeros(n)
        step = 1.0 if blend <= 0 else 1.0 / blend
        level, pos = 0.0, 0
        bounds = [s for s, *_ in switches] + [n]
        targets = [0.0] + [0.0 if to == SHADOW else 1.0 for _, to, *_ in switches]
        for i, end in enumerate(bounds):
            seg = np.arange(end - pos)
            tgt = targets[i]
            if i == 0:
                vals = np.zeros(end - pos)  # starts on the PID
            elif tgt >= level:
                vals = np.minimum(level + step * (seg + 1), tgt)
            else:
                vals = np.maximum(level - step * (seg + 1), tgt)
            a[pos:end] = vals
            if end > pos:
                level = float(vals[-1])
            pos = end
        return a, switches


def _register():
    from .registry import register

    @register("supervised")
    def _supervised(cfg, art, loop):
        s = cfg["supervisor"]
        return Supervisor(s["learned"], float(s["window_ms"]), float(s["ratio"]), float(s["dwell_ms"]),
                          float(s["blend_ms"]), float(s["fallback_hold_ms"]))


_register()

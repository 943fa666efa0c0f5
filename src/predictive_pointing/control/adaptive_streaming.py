"""The adaptive feedforward (``feedforward_adaptive``) one sample at a time: what a real-time service runs.

:class:`~predictive_pointing.control.adaptive.AdaptiveFeedforward` computes a whole segment at
once (all blocks' Gram matrices batched, all solves one LAPACK call). This is the same
algorithm as a causal state machine, ``step(d[k]) -> u[k]``: it buffers the current block's
regressor rows and, when a block of ``B`` targets is complete, refits with the *same*
functions the batch path uses on those rows (``adaptive._block_grams``, the forgetting
recursion's arithmetic, ``safe_refit.conditioning_ridge``, ``adaptive._solve_stack``,
``safe_refit.validate``), so the solutions agree to rounding (tested to 1e-9 of the command).
The new solution takes effect ``update_lag`` samples after its last target, crossfaded over
``crossfade`` samples (``safe_refit.crossfade_correction``'s weights), exactly as in the batch.

Cost: a few tens of microseconds a sample; the one sample per block that refits (both axes)
costs a Gram of ``B x p``, a Cholesky and a solve of ``p = taps + 1`` (about 0.3-1 ms in
numpy). A C implementation would spread that solve over the ``update_lag`` samples it has.

Not covered (the batch has them): ``mode: rls``; per-frame validity (targets whose window
saw an invalid frame are left out in the batch; here every frame is valid).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..errors import ConfigError
from .adaptive import AdaptSettings, _block_grams, _solve_stack
from .safe_refit import conditioning_ridge, validate


class _DF2T:
    """One ``(b, a)`` difference equation per sample, ``lfilter``'s direct form II transposed, steady start."""

    def __init__(self, b, a):
        b = np.atleast_1d(np.asarray(b, dtype=float))
        a = np.atleast_1d(np.asarray(a, dtype=float))
        b, a = b / a[0], a / a[0]
        n = max(b.size, a.size)
        self.b_arr = np.concatenate([b, np.zeros(n - b.size)])
        self.a_arr = np.concatenate([a, np.zeros(n - a.size)])
        self.b, self.a, self.n = self.b_arr.tolist(), self.a_arr.tolist(), n
        from .closed_loop import _steady_zi

        self.zi = _steady_zi(self.b_arr, self.a_arr) if n > 1 else np.zeros(0)
        self.z = [0.0] * (n - 1)

    def start(self, x0: float) -> None:
        self.z = (self.zi * float(x0)).tolist()

    def step(self, x: float) -> float:
        b, a, z, n = self.b, self.a, self.z, self.n
        if n == 1:
            return x * b[0]
        y = z[0] + b[0] * x
        for i in range(n - 2):
            z[i] = z[i + 1] + x * b[i + 1] - y * a[i + 1]
        z[n - 2] = x * b[n - 1] - y * a[n - 1]
        return y

    @property
    def next_output(self) -> float:
        """The output at the next sample when ``b[0] = 0`` (strictly proper): ``z[0]``."""
        return self.z[0] if self.n > 1 else 0.0


class _History:
    """The last ``span`` values of one series, oldest first, held at the first value before the start."""

    def __init__(self, span: int):
        self.span = int(span)
        self.cap = max(8 * self.span, 4096)
        self.buf = np.zeros(self.cap)
        self.pos = -1

    def push(self, v: float) -> None:
        if self.pos < 0:
            self.buf[: self.span] = v
            self.pos = self.span - 1
            return
        if self.pos + 1 >= self.cap:
            self.buf[: self.span - 1] = self.buf[self.cap - self.span + 1 :]
            self.pos = self.span - 2
        self.pos += 1
        self.buf[self.pos] = v

    def lags(self, L: int, taps: int) -> np.ndarray:
        """``x[k - L - i]`` for ``i = 0..taps-1`` (newest first), ``k`` the newest sample."""
        end = self.pos - L + 1
        return self.buf[end - taps : end][::-1]


class StreamingAdaptiveFeedforward:
    """Per-sample form of ``AdaptiveFeedforward.run`` (module docstring).

    ``h (axes, taps)``: the offline FIR; ``L``: its dead time; ``mirror_b, mirror_a``: the
    model mirror (``loop.mirror_model``) in ``lfilter`` form; ``update_lag``:
    ``AdaptiveFeedforward.update_lag(loop)``; ``ts``: the sample period.
    """

    def __init__(self, h, L: int, mirror_b, mirror_a, settings: AdaptSettings, intercept: bool, update_lag: int,
                 ts: float):
        self.h = np.atleast_2d(np.asarray(h, dtype=float))
        self.axes, self.taps = self.h.shape
        self.L = int(L)
        self.settings = settings
        if settings.mode != "block":
            raise ConfigError(f"adaptive.feedforward.mode: the per-sample form covers mode block, got {settings.mode!r}")
        self.one = 1 if intercept else 0
        self.p = self.taps + self.one
        self.lag = int(update_lag)
        if self.lag < 1:
            raise ConfigError(f"feedforward_adaptive: update_lag must be >= 1, got {self.lag}")
        self.first = self.L + self.taps
        self.B = int(settings.block)
        self.lam = settings.forgetting(ts)
        self.mirror = (np.asarray(mirror_b, dtype=float), np.asarray(mirror_a, dtype=float))
        self.reset()

    @classmethod
    def from_controller(cls, ctrl, loop) -> "StreamingAdaptiveFeedforward":
        """From a configured :class:`~predictive_pointing.control.adaptive.AdaptiveFeedforward` and its loop."""
        from .closed_loop import tf_coefficients

        b, a = tf_coefficients(loop.mirror_model)
        return cls(ctrl.fir.h, ctrl.fir.L, b, a, ctrl.settings, ctrl.intercept, ctrl.update_lag(loop), loop.ts)

    def reset(self) -> None:
        n_ax, p = self.axes, self.p
        self.k = -1
        self.c = np.zeros(n_ax)
        self.filters = [_DF2T(*self.mirror) for _ in range(n_ax)]
        span = self.L + self.taps
        self.d_hist = [_History(span) for _ in range(n_ax)]
        self.g_hist = [_History(span) for _ in range(n_ax)]
        self.rows = np.zeros((n_ax, self.B, p))
        self.targets = np.zeros((n_ax, self.B, 1))
        self.fill = 0  # rows of the current block
        self.blocks = 0  # completed blocks
        self.theta0 = np.zeros((p, 1))
        self.latest = [self.theta0] * n_ax  # the newest solution per axis (in force once its start is reached)
        self.active = [self.theta0] * n_ax
        self.R = [None] * n_ax
        self.r = [None] * n_ax
        self.pending: deque = deque()  # (start sample, [theta per axis], [delta per axis])
        self.fade = None  # (start sample, [delta per axis])
        self.log: list[dict] = []  # one entry per refit and axis: what the safe refits did

    def step(self, d) -> np.ndarray:
        """Command ``u[k]`` (axes,) for the measurement ``d[k]`` (axes,)."""
        self.k += 1
        k = self.k
        d = np.asarray(d, dtype=float)
        one, taps, L = self.one, self.taps, self.L
        if k == 0:
            self.c = d.copy()
            for f, v in zip(self.filters, d.tolist()):
                f.start(v)
        while self.pending and self.pending[0][0] == k:  # a refit takes effect: crossfade from the old solution
            start, thetas, deltas = self.pending.popleft()
            self.active = thetas
            self.fade = (start, deltas)
        u = np.empty(self.axes)
        learn = k >= self.first
        F = int(self.settings.safety.crossfade)
        for i in range(self.axes):
            x = float(d[i])
            self.d_hist[i].push(x)
            self.g_hist[i].push(self.filters[i].step(x))
            win = self.d_hist[i].lags(L, taps)
            h0 = self.h[i]
            u_static = float(h0 @ win)
            psi = np.empty(self.p)
            if one:
                psi[0] = 1.0
            np.subtract(win, self.c[i], out=psi[one:])
            th = self.active[i]
            out = float(psi @ th[:, 0])
            if self.fade is not None and F:
                j = k - self.fade[0]
                if j < F:
                    a = (j + 1.0) / (F + 1.0)
                    out += float(-(1.0 - a) * (psi @ self.fade[1][i][:, 0]))
            u[i] = u_static + out
            if learn:
                gwin = self.g_hist[i].lags(L, taps)
                row = self.rows[i, self.fill]
                if one:
                    row[0] = 1.0
                np.subtract(gwin, self.c[i], out=row[one:])
                self.targets[i, self.fill, 0] = x - float(gwin @ h0)
        if learn:
            self.fill += 1
            if self.fill == self.B:
                self._refit()
                self.fill = 0
        return u

    def _refit(self) -> None:
        """Block ``self.blocks`` complete (its last target is sample ``k``): the safe refit of each axis."""
        s = self.settings
        if s.frozen:
            self.blocks += 1
            return
        safety = s.safety
        B, p, V, g = self.B, self.p, int(safety.holdout), s.blend
        decay = self.lam**B
        thetas, deltas = [], []
        for i in range(self.axes):
            Phi, Y = self.rows[i], self.targets[i]
            if self.blocks == 0:
                R0 = (s.prior_samples / B) * (Phi.T @ Phi)
                self.R[i], self.r[i] = R0, R0 @ self.theta0
            D, dd, held = _block_grams(lambda j0, j1, Phi=Phi, Y=Y: (Phi, Y), 0, 1, B, self.lam, p, 1, holdout=V)
            D[0] += decay * self.R[i]  # adaptive._forget_blocks' arithmetic
            dd[0] += decay * self.r[i]
            self.R[i], self.r[i] = D[0].copy(), dd[0].copy()
            R, r = D, dd
            if V:
                R -= held[0]
                r -= held[1]
            trace_p = np.trace(R, axis1=1, axis2=2) / p
            mu = s.anchor * trace_p
            ridge, cond = conditioning_ridge(R, safety.max_condition)
            mu = mu + ridge
            R[:, np.arange(p), np.arange(p)] += mu[:, None]
            theta_ls = _solve_stack(R, r + mu[:, None, None] * self.theta0[None])
            prev = self.latest[i]
            entry = {"sample": self.k + self.lag, "axis": i, "condition": float(cond[0]),
                     "ridge": float(ridge[0] / max(trace_p[0], 1e-300)), "accepted": True, "scale": 1.0,
                     "error_ratio": math.nan}
            if V:
                th, acc, sc, ratio = validate(theta_ls, prev, *held, safety.trust, g)
                new = th[0]
                entry.update(accepted=bool(acc[0]), scale=float(sc[0]), error_ratio=float(ratio[0]))
            elif g == 1.0:
                new = theta_ls[0]
            else:
                new = g * theta_ls[0]
                new += (1.0 - g) * prev
            self.log.append(entry)
            thetas.append(new)
            deltas.append(new - prev)
            self.latest[i] = new
        self.blocks += 1
        self.pending.append((self.k + self.lag, thetas, deltas))

    def run(self, xy: np.ndarray) -> np.ndarray:
        """Stream a whole series ``(axes, n)`` from a fresh state (tests)."""
        xy = np.asarray(xy, dtype=float)
        self.reset()
        out = np.empty_like(xy)
        for k in range(xy.shape[1]):
            out[:, k] = self.step(xy[:, k])
        return out

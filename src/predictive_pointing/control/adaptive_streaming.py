"""The adaptive controllers one sample at a time: what a real-time service runs.

:class:`~predictive_pointing.control.adaptive.AdaptiveFeedforward` (``feedforward_adaptive``) and
:class:`~predictive_pointing.control.adaptive.AdaptiveLinearForecaster` (``linear_adaptive``'s
predictor) compute a whole segment at once (all blocks' Gram matrices batched, all solves one
LAPACK call). Here each is a causal state machine, ``step(d[k]) -> u[k]`` (or the forecast), on
one engine, :class:`BlockRefits`: it buffers the current block's regressor rows and targets and
refits with the *same* arithmetic the batch uses (``adaptive._block_grams``' split of a block into
its older and held-out rows, the forgetting recursion, ``safe_refit.conditioning_ridge``,
``adaptive._solve_stack``, ``safe_refit.validate``; the last three of one matrix with LAPACK called
directly, :func:`ridge_one`, ``dgesv``, :func:`validate_one`), so the solutions agree to rounding
(tested to 1e-9 of the command; bit for bit with the numpy forms they replace). A new solution takes
effect ``lag`` samples after its last target, crossfaded over ``crossfade`` samples
(``safe_refit.crossfade_correction``'s weights), as in the batch.

Spread refits (real-time cost): a refit's work is split into steps: the Gram matrices of a block's
older rows and the previous refit's forgetting share as soon as those rows exist (one fitted unit a
sample, while the ``holdout`` newest rows still arrive), then per fitted unit (an axis of the
feedforward; the one regressor both axes of the linear predictor share) four steps inside the ``lag``
samples after the block's last target (the feedforward's ``update_lag``, 4 samples at the default
timing, for 2 axes; the predictor's ``horizon``): the held-out Gram matrices and the forgetting
recursion, the conditioning ridge, the solve, the validation. Which sample runs which is planned once
(:func:`spread`, by the relative costs :data:`COST`). The Gram matrices are products over a block's
rows, not sums of per-row updates: the fits are nearly singular and a different summation order moves
the command by more than 1e-9 (docs/bench.md). The arithmetic is the same as refitting at once; only
when it happens changes.

Invalid frames (``valid`` per axis, as ``controllers.frames_seen``): the caller passes the held
last valid frame (what the batch is given) and the flags; a target whose regressor window saw an
invalid frame (``adaptive.invalid_targets``' span) becomes a zero row, as in the batch.

Saturation feedback (``actuator.saturation_feedback``, ``adaptive.saturation_feedback``): with
``saturation_feedback=True`` each :meth:`~StreamingAdaptiveFeedforward.step` is completed by
``saturated(flags)``, where the actuator's limits acted on the command of that sample (known only
after it went through the actuator: ``control.actuator.ActuatorStep``, or the PID servo's
``ServoStep``); every target within ``MIRROR_MEMORY`` samples after such a sample (per axis for
the feedforward, either axis for the linear predictor, whose one row uses both) becomes a zero row.
The batch reaches the same answer as the fixed point of whole-segment runs (``adaptive.fixed_point``):
it is the causal one, which this computes directly.

Not covered: ``mode: rls``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from scipy.linalg.lapack import dgesv, dpotrf  # module level: an engine stays deep-copyable (the bridges' copies)

from ..errors import ConfigError
from .adaptive import MIRROR_MEMORY, AdaptSettings, _solve_stack
from .safe_refit import conditioning_ridge


def df2t_filter(b, a) -> tuple[list, list, list]:
    """``(b, a, zi)`` of ``lfilter``'s direct form II transposed (normalised, padded), ``zi`` its steady state
    for a unit input."""
    from .closed_loop import _steady_zi

    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b, a = b / a[0], a / a[0]
    n = max(b.size, a.size)
    b = np.concatenate([b, np.zeros(n - b.size)])
    a = np.concatenate([a, np.zeros(n - a.size)])
    zi = _steady_zi(b, a) if n > 1 else np.zeros(0)
    return b.tolist(), a.tolist(), zi.tolist()


def df2t_step(b, a, z, x: float) -> float:
    """One sample of the direct form II transposed filter ``(b, a)`` with state ``z`` (updated in place)."""
    n = len(b)
    if n == 1:
        return x * b[0]
    y = z[0] + b[0] * x
    for i in range(n - 2):
        z[i] = z[i + 1] + x * b[i + 1] - y * a[i + 1]
    z[n - 2] = x * b[n - 1] - y * a[n - 1]
    return y


class _DF2T:
    """One ``(b, a)`` difference equation per sample, ``lfilter``'s direct form II transposed, steady start."""

    def __init__(self, b, a):
        self.b, self.a, zi = df2t_filter(b, a)
        self.n = len(self.b)
        self.zi = np.asarray(zi, dtype=float)
        self.z = [0.0] * (self.n - 1)

    def start(self, x0: float) -> None:
        self.z = (self.zi * float(x0)).tolist()

    def step(self, x: float) -> float:
        return df2t_step(self.b, self.a, self.z, x)

    @property
    def next_output(self) -> float:
        """The output at the next sample when ``b[0] = 0`` (strictly proper): ``z[0]``."""
        return self.z[0] if self.n > 1 else 0.0


class _History:
    """The last ``span`` values of one series, oldest first, held at the first value before the start."""

    def __init__(self, span: int):
        self.span = max(int(span), 1)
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

    def window(self, taps: int) -> np.ndarray:
        """The newest ``taps`` values, oldest first (contiguous)."""
        return self.buf[self.pos - taps + 1 : self.pos + 1]


class BlockRefits:
    """The safe block refits of ``adaptive.forgetting_ls`` (mode ``block``), one target at a time, spread.

    ``units`` independent fits of ``theta (p, m)`` (from 0): per target :meth:`add` one row
    ``(units, p)`` and target ``(units, m)``; :meth:`begin` at the start of each output sample
    activates the solutions due; :meth:`output` is ``psi . theta`` (+ the crossfade) of one unit;
    :meth:`work` (at the end of each sample) does one step of the pending refits, more only where
    a deadline needs it. A block's solution is in force from ``lag`` samples after its last target.
    """

    def __init__(self, p: int, m: int, units: int, settings: AdaptSettings, lam: float, lag: int):
        if settings.mode != "block":
            raise ConfigError(f"adaptive.mode: the per-sample form covers mode block, got {settings.mode!r}")
        self.p, self.m, self.units = int(p), int(m), int(units)
        self.settings, self.lam, self.lag = settings, float(lam), int(lag)
        if self.lag < 1:
            raise ConfigError(f"adaptive: update lag must be >= 1, got {self.lag}")
        self.B = int(settings.block)
        self.V = int(settings.safety.holdout)
        self.F = int(settings.safety.crossfade)
        sw = np.sqrt(self.lam) ** np.arange(self.B - 1, -1, -1, dtype=float)  # newest row weight 1
        self.sw = sw[:, None]
        self._sw = sw.tolist()
        self.wsum = float(np.sum(sw[self.B - self.V :] ** 2)) if self.V else 0.0
        self.decay = self.lam**self.B
        self.kmax = float(settings.safety.max_condition)
        self.diag = np.arange(self.p)
        # the steps after a block's last target J, in order, and the sample (J + offset) each runs at: the
        # contiguous split over the lag samples whose costliest sample is cheapest (:data:`COST`)
        self._post = [(i, name) for i in range(self.units) for name in ("_held", "_ridge", "_solve", "_validate")]
        self.plan = spread([COST[name] for _, name in self._post], self.lag)
        #: True: :meth:`work` leaves the sample's planned steps to :meth:`background` (a real-time loop's
        #: idle time after the reply); the next :meth:`begin` does any left over: the same steps in the
        #: same order either way, so the same solutions from the same samples
        self.deferred = False
        self.reset()

    def reset(self) -> None:
        u, B, p, m = self.units, self.B, self.p, self.m
        self.bufs = [(np.zeros((u, B, p)), np.zeros((u, B, m))) for _ in range(2)]  # filling / being refitted
        V = max(self.V, 1)  # the held-out rows x sqrt(forgetting weight), scaled as they arrive
        self.held_scaled = [(np.zeros((u, V, p)), np.zeros((u, V, m))) for _ in range(2)]
        self.cur = 0
        self.fill = 0
        self.blocks = 0
        self.theta0 = np.zeros((p, m))
        self.latest = [self.theta0] * u
        self.active = [self.theta0] * u
        self.R = [None] * u
        self.r = [None] * u
        self.jobs: deque = deque()  # (deadline sample, step name, job, unit): plain data, so a copy is independent
        self.pending: deque = deque()  # (start sample, thetas, deltas)
        self.fade = None  # (start sample, deltas)
        self.log: list[dict] = []
        self._job = None
        self._k = -1  # the last sample :meth:`work` was called for
        self.steps = 0  # refit steps done (diagnostics: which samples did refit work)

    # ---------------------------------------------------------------- per sample
    def begin(self, k: int) -> None:
        """Sample ``k`` starts: every refit due by now is finished and the ones starting at ``k`` take effect."""
        while self.jobs and self.jobs[0][0] < k:
            self._do()
        while self.pending and self.pending[0][0] <= k:
            start, thetas, deltas = self.pending.popleft()
            self.active = thetas
            self.fade = (start, deltas)

    def output(self, i: int, psi: np.ndarray, k: int) -> np.ndarray:
        """``psi . theta`` (m,) of unit ``i`` at sample ``k``, with the crossfade of the last change."""
        out = psi @ self.active[i]
        if self.fade is not None and self.F:
            j = k - self.fade[0]
            if j < self.F:
                a = (j + 1.0) / (self.F + 1.0)
                out = out - (1.0 - a) * (psi @ self.fade[1][i])
        return out

    def row(self):
        """``(Phi (units, p), Y (units, m))``: the views to write the next target's rows into."""
        Phi, Y = self.bufs[self.cur]
        return Phi[:, self.fill], Y[:, self.fill]

    def add(self, k: int) -> None:
        """The rows written into :meth:`row` are target ``k``'s; a held-out row is scaled by its forgetting weight's
        root as it arrives (``_block_grams``' ``Phi * sw``, the same products: less work after the block's end)."""
        f, B, V = self.fill, self.B, self.V
        if V and f >= B - V and not self.settings.frozen:
            w = self._sw[f]
            (Phi, Y), (Ps, Ys) = self.bufs[self.cur], self.held_scaled[self.cur]
            np.multiply(Phi[:, f], w, out=Ps[:, f - B + V])
            np.multiply(Y[:, f], w, out=Ys[:, f - B + V])
        self.fill += 1
        if self.settings.frozen:
            if self.fill == self.B:
                self.fill = 0
            return
        B, V = self.B, self.V
        if V and self.fill == B - V:  # the older rows are complete: their Gram matrices, ahead of time
            J = k + V  # this block's last target
            job = {"buf": self.cur, "J": J, "old": [None] * self.units, "thetas": [None] * self.units,
                   "deltas": [None] * self.units, "fit": [None] * self.units}
            self._job = job
            for i in range(self.units):  # one a sample (holdout >= units samples before they are needed)
                self.jobs.append((min(k + i, J), "_older", job, i, COST["_older"]))
        if self.fill == B:
            if not V:
                self._job = {"buf": self.cur, "J": k, "old": None, "thetas": [None] * self.units,
                             "deltas": [None] * self.units, "fit": [None] * self.units}
            job = self._job
            for (i, name), at in zip(self._post, self.plan):
                self.jobs.append((k + at, name, job, i, COST[name]))
            self.fill = 0
            self.cur ^= 1
            self.blocks += 1

    def work(self, k: int) -> None:
        """End of sample ``k``: the pending refits' steps planned for ``k`` (:attr:`plan`); with
        :attr:`deferred`, none (:meth:`background` does them)."""
        self._k = k
        if not self.deferred:
            self.background()

    def background(self) -> None:
        """The steps planned up to the last sample :meth:`work` saw (after its command was answered)."""
        jobs, k = self.jobs, self._k
        while jobs and jobs[0][0] <= k:
            self._do()

    def _do(self) -> None:
        self.steps += 1
        _, name, job, i, _cost = self.jobs.popleft()
        getattr(self, name)(job, i)

    # ---------------------------------------------------------------- the refit's steps
    def _older(self, job: dict, i: int) -> None:
        """Unit ``i``, while the held-out rows still arrive: the older rows' Gram matrices and the previous
        refit's share ``decay R`` (the forgetting recursion's product; the sums wait for the held-out rows)."""
        Phi, Y = self.bufs[job["buf"]]
        n = self.B - self.V
        Ps = Phi[i, :n] * self.sw[:n]
        Ys = Y[i, :n] * self.sw[:n]
        PsT = Ps.T
        prev = None if self.R[i] is None else (self.decay * self.R[i], self.decay * self.r[i])
        job["old"][i] = (PsT @ Ps, PsT @ Ys, prev)

    def _held(self, job: dict, i: int) -> None:
        """Unit ``i``: the block's Gram matrices (its held-out rows' now) and the forgetting recursion, in the
        batch's order: ``R = (D_old + D_v) + decay R_prev``, the fit's ``R - D_v`` (``adaptive.forgetting_ls``)."""
        s, B, V = self.settings, self.B, self.V
        Phi, Y = self.bufs[job["buf"]]
        Phi, Y = Phi[i], Y[i]
        prev = job["old"][i][2] if V else None
        if self.R[i] is None:  # the first block: the prior, theta0 as N0 samples of its data
            R0 = (s.prior_samples / B) * (Phi.T @ Phi)
            self.R[i], self.r[i] = R0, R0 @ self.theta0
        if prev is None:
            prev = (self.decay * self.R[i], self.decay * self.r[i])
        held = None
        if V:
            Pv, Yv = self.held_scaled[job["buf"]]
            Pv, Yv = Pv[i], Yv[i]
            PvT = Pv.T
            Dv, dv = PvT @ Pv, PvT @ Yv
            yy = float(np.vdot(Yv, Yv))
            D_old, d_old, _ = job["old"][i]
            job["old"][i] = None
            D, dd = D_old + Dv, d_old + dv
        else:
            Ps, Ys = Phi * self.sw, Y * self.sw
            D, dd = Ps.T @ Ps, Ps.T @ Ys
        D += prev[0]  # adaptive._forget_blocks' arithmetic
        dd += prev[1]
        self.R[i], self.r[i] = D, dd  # kept: the fit works on its own arrays
        if V:
            job["fit"][i] = (D - Dv, dd - dv, (Dv, dv, yy))
        else:
            job["fit"][i] = (D.copy(), dd.copy(), None)

    def _ridge(self, job: dict, i: int) -> None:
        """Unit ``i``: the anchor and the conditioning ridge: ``safe_refit.conditioning_ridge`` of one matrix
        with LAPACK's Cholesky called directly (:func:`ridge_one`)."""
        R, r, held = job["fit"][i]
        trace_p = float(R.trace()) / self.p
        ridge, cond = ridge_one(R, self.kmax, trace_p)
        job["fit"][i] = (R, r, self.settings.anchor * trace_p + ridge, ridge, cond, trace_p, held)

    def _solve(self, job: dict, i: int) -> None:
        """Unit ``i``: the ridge added, one solve (LAPACK ``dgesv``: ``_solve_stack``'s ``numpy.linalg.solve``
        without its wrapper, the same numbers)."""
        R, r, mu, ridge, cond, trace_p, held = job["fit"][i]
        if mu != 0.0:
            R[self.diag, self.diag] += mu
            r = r + mu * self.theta0
        # R is exactly symmetric (syrk's mirrored triangle, symmetric sums): R.T is the same matrix in
        # Fortran order, handed to LAPACK without a transposing copy
        _, _, theta_ls, info = dgesv(R.T, r)
        if info != 0:  # singular: the batch's least-squares fallback
            theta_ls = _solve_stack(R[None], r[None])[0]
        job["fit"][i] = (theta_ls, ridge, cond, trace_p, held)

    def _validate(self, job: dict, i: int) -> None:
        """Unit ``i``: the trust region and the held-out validation (or the blend); the last unit schedules the
        new solutions."""
        s = self.settings
        theta_ls, ridge, cond, trace_p, held = job["fit"][i]
        job["fit"][i] = None
        prev = self.latest[i]
        g = s.blend
        entry = {"sample": job["J"] + self.lag, "axis": i, "condition": cond,
                 "ridge": ridge / max(trace_p, 1e-300), "accepted": True, "scale": 1.0,
                 "error_ratio": math.nan}
        if held is not None:
            new, acc, sc, ratio = validate_one(theta_ls, prev, *held, self.wsum, s.safety.trust, g)
            entry.update(accepted=acc, scale=sc, error_ratio=ratio)
        elif g == 1.0:
            new = theta_ls
        else:
            new = g * theta_ls
            new += (1.0 - g) * prev
        self.log.append(entry)
        job["thetas"][i], job["deltas"][i] = new, new - prev
        self.latest[i] = new
        if i == self.units - 1:
            self.pending.append((job["J"] + self.lag, job["thetas"], job["deltas"]))


def spread(costs: list[float], samples: int) -> list[int]:
    """The sample offset ``0 .. samples - 1`` of each of a sequence of steps (in order, several a sample
    allowed) that makes the largest per-sample sum of ``costs`` smallest (exhaustive: a few steps)."""
    n = len(costs)
    if samples >= n:
        return list(range(n))
    best: dict = {}

    def split(first: int, left: int) -> tuple[float, list[int]]:  # steps first.. over `left` samples
        if left == 1:
            return sum(costs[first:]), [n - first]
        key = (first, left)
        if key not in best:
            opts = []
            for take in range(0, n - first + 1):
                rest, sizes = split(first + take, left - 1)
                opts.append((max(sum(costs[first : first + take]), rest), [take] + sizes))
            best[key] = min(opts, key=lambda o: o[0])
        return best[key]

    sizes = split(0, samples)[1]
    return [s for s, size in enumerate(sizes) for _ in range(size)]


def ridge_one(R: np.ndarray, max_condition: float, trace_p: float) -> tuple[float, float]:
    """``safe_refit.conditioning_ridge(R[None], max_condition)`` of one symmetric ``R (p, p)`` as floats
    ``(mu, condition)``, with LAPACK ``dpotrf`` called directly (the wrapper costs more than the factorisation
    at ``p = 65``); ``trace_p = trace(R) / p``. The same rule: squared Cholesky pivots, and where ``R`` is
    numerically singular first ``trace_p / max_condition`` (then ``condition = inf``)."""
    k = float(max_condition)
    c, info = dpotrf(R.T, lower=0, clean=0)  # R symmetric: the Fortran-order view is the same matrix
    base = 0.0
    if info != 0:
        base = trace_p / (k if math.isfinite(k) else 1e12) + 1e-300
        Rb = R.copy()
        Rb[np.diag_indices_from(Rb)] += base
        c, info = dpotrf(Rb, lower=0, clean=0)
        if info != 0:  # pragma: no cover - not even shifted: the library's eigenvalue path
            mu, cond = conditioning_ridge(R[None], k)
            return float(mu[0]), float(cond[0])
    piv = c.diagonal()  # positive: the max / min of the squares are the squares of the max / min
    pmax, pmin = float(piv.max()) ** 2, float(piv.min()) ** 2
    cond = pmax / pmin if (base == 0.0 and pmin > 0) else math.inf
    if not math.isfinite(k):
        return base, cond
    return base + max(0.0, (pmax - k * pmin) / (k - 1.0)), cond


def validate_one(candidate: np.ndarray, theta: np.ndarray, Dv: np.ndarray, dv: np.ndarray, yy: float,
                 wsum: float, trust: float, blend: float = 1.0) -> tuple[np.ndarray, bool, float, float]:
    """``safe_refit.validate`` of one block, its arithmetic without the stacks: ``(theta in force,
    accepted, scale, error_ratio)`` from the held-out fit ``candidate (p, m)`` and the solution in use ``theta``."""
    bound2 = trust * trust if math.isfinite(trust) else math.inf
    w = max(float(wsum), 1e-300)
    dot = np.vdot
    delta = blend * (candidate - theta)
    Dtheta = Dv @ theta
    change = dot(delta, Dv @ delta)  # |Phi delta|^2 on the held-out targets
    target = float(yy)
    s = 1.0
    if change > bound2 * target and change > 0:
        s = math.sqrt(bound2 * target / change)
    gain = dot(delta, dv) - dot(delta, Dtheta)
    err_use = max(target - 2.0 * dot(theta, dv) + dot(theta, Dtheta), 0.0)
    diff = s * s * change - 2.0 * s * gain
    ratio = float((err_use + diff) / err_use) if err_use > 1e-300 * w else math.nan
    if diff < 0:
        return theta + s * delta, True, s, ratio
    return theta, False, s, ratio


#: relative cost of a refit's steps (medians in the stream, p = 65, B = 256, holdout 64, one thread, 2 shared
#: cores: 81, 43, 53, 47 and 33 us); only their ratios matter (:func:`spread`)
COST = {"_older": 0.8, "_held": 0.45, "_ridge": 0.55, "_solve": 0.45, "_validate": 0.35}


class _Taint:
    """Whether a target's window (``span`` samples back, inclusive) saw an invalid frame (``adaptive.invalid_targets``)."""

    def __init__(self, span: int, axes: int):
        self.span = int(span)
        self.last = [-(10**18)] * axes

    def mark(self, k: int, valid) -> None:
        if valid is not None:
            for i, v in enumerate(valid):
                if not v:
                    self.last[i] = k

    def bad(self, i: int, k: int) -> bool:
        return k - self.last[i] <= self.span


class StreamingAdaptiveFeedforward:
    """Per-sample form of ``AdaptiveFeedforward.run`` (module docstring).

    ``h (axes, taps)``: the offline FIR; ``L``: its dead time; ``mirror_b, mirror_a``: the
    model mirror (``loop.mirror_model``) in ``lfilter`` form; ``update_lag``:
    ``AdaptiveFeedforward.update_lag(loop)``; ``ts``: the sample period.
    """

    def __init__(self, h, L: int, mirror_b, mirror_a, settings: AdaptSettings, intercept: bool, update_lag: int,
                 ts: float, saturation_feedback: bool = False):
        #: True: every :meth:`step` is followed by :meth:`saturated` (where the actuator's limits acted on this
        #: sample's command), and the targets a limit touched are left out (module docstring)
        self.feedback = bool(saturation_feedback)
        self.h = np.atleast_2d(np.asarray(h, dtype=float))
        self.axes, self.taps = self.h.shape
        self.L = int(L)
        self.settings = settings
        self.one = 1 if intercept else 0
        self.p = self.taps + self.one
        self.lag = int(update_lag)
        if self.lag < 1:
            raise ConfigError(f"feedforward_adaptive: update_lag must be >= 1, got {self.lag}")
        self.first = self.L + self.taps
        self.engine = BlockRefits(self.p, 1, self.axes, settings, settings.forgetting(ts), self.lag)
        self.mirror = (np.asarray(mirror_b, dtype=float), np.asarray(mirror_a, dtype=float))
        self.reset()

    @classmethod
    def from_controller(cls, ctrl, loop) -> "StreamingAdaptiveFeedforward":
        """From a configured :class:`~predictive_pointing.control.adaptive.AdaptiveFeedforward` and its loop."""
        from .closed_loop import tf_coefficients

        b, a = tf_coefficients(loop.mirror_model)
        return cls(ctrl.fir.h, ctrl.fir.L, b, a, ctrl.settings, ctrl.intercept, ctrl.update_lag(loop), loop.ts)

    @property
    def log(self) -> list[dict]:
        return self.engine.log

    def reset(self) -> None:
        n_ax = self.axes
        self.k = -1
        self.c = np.zeros(n_ax)
        self.filters = [_DF2T(*self.mirror) for _ in range(n_ax)]
        span = self.L + self.taps
        self.d_hist = [_History(span) for _ in range(n_ax)]
        self.g_hist = [_History(span) for _ in range(n_ax)]
        self.taint = _Taint(self.L + self.taps + MIRROR_MEMORY, n_ax)
        self.sat = _Taint(MIRROR_MEMORY, n_ax)  # saturation feedback: a limit acted within MIRROR_MEMORY samples
        self.pending = None  # this sample's targets, until saturated() (feedback)
        self.bad_frames = [deque() for _ in range(n_ax)]  # per axis: invalid frames still inside the regressor window
        self.engine.reset()

    def background(self) -> None:
        """Idle-time refit steps (``engine.deferred``; :meth:`BlockRefits.background`)."""
        self.engine.background()

    def step(self, d, valid=None, static=None) -> np.ndarray:
        """Command ``u[k]`` (axes,) for the measurement ``d[k]`` (axes,): the held last valid frame where
        ``valid`` (axes,) says the frame is not to be trusted (then no target that saw it is learnt from,
        and where the correction's regressor window holds one the command is the static one,
        ``adaptive.held_windows``). ``static`` (axes,): the static command to add the correction to (the
        batch's: the static feedforward's, invalid frames bridged); None: the FIR on the held frames."""
        if self.pending is not None:
            raise RuntimeError("StreamingAdaptiveFeedforward: saturation feedback on: call saturated() after each step")
        self.k += 1
        k = self.k
        d = np.asarray(d, dtype=float)
        one, taps, L = self.one, self.taps, self.L
        if k == 0:
            self.c = d.copy()
            for f, v in zip(self.filters, d.tolist()):
                f.start(v)
        eng = self.engine
        eng.begin(k)
        self.taint.mark(k, valid)
        u = np.empty(self.axes)
        learn = k >= self.first
        targets_k = [None] * self.axes  # per axis: (x, G_model window) of target k, or None (left out)
        psi = np.empty(self.p)
        if one:
            psi[0] = 1.0
        for i in range(self.axes):
            x = float(d[i])
            self.d_hist[i].push(x)
            self.g_hist[i].push(self.filters[i].step(x))
            win = self.d_hist[i].lags(L, taps)
            h0 = self.h[i]
            bad = self.bad_frames[i]
            if valid is not None and not valid[i]:
                bad.append(k)
            while bad and bad[0] < k - L - taps + 1:
                bad.popleft()
            base = float(h0 @ win) if static is None else float(static[i])
            if bad and bad[0] <= k - L:  # the correction reads a held frame: the static command (held_windows)
                u[i] = base
            else:
                np.subtract(win, self.c[i], out=psi[one:])
                u[i] = base + float(eng.output(i, psi, k)[0])
            if learn and not self.taint.bad(i, k):
                # a view, as before (no copy: a contiguous copy takes another BLAS path in `gwin @ h`, other rounding);
                # valid until the next step's push
                targets_k[i] = (x, self.g_hist[i].lags(L, taps))
        self.pending = (k, learn, targets_k)
        if not self.feedback:
            self._learn(None)
        return u

    def saturated(self, sat) -> None:
        """Where the actuator's limits acted on this sample's command (axes,) (``Actuator.apply``'s flag): the
        targets within ``MIRROR_MEMORY`` samples after it are left out of the refits (``adaptive``'s
        saturation feedback, its causal fixed point); then this sample's target is added."""
        if self.pending is None:
            raise RuntimeError("StreamingAdaptiveFeedforward.saturated: no step to complete")
        self._learn(sat)

    def _learn(self, sat) -> None:
        k, learn, targets_k = self.pending
        self.pending = None
        eng, one, h = self.engine, self.one, self.h
        if sat is not None:
            self.sat.mark(k, [not bool(v) for v in sat])
        if learn:
            rows, targets = eng.row()
            for i in range(self.axes):
                row = rows[i]
                t = targets_k[i]
                if t is None or (sat is not None and self.sat.bad(i, k)):  # left out: a zero row
                    row[:] = 0.0
                    targets[i, 0] = 0.0
                    continue
                x, gwin = t
                if one:
                    row[0] = 1.0
                np.subtract(gwin, self.c[i], out=row[one:])
                targets[i, 0] = x - float(gwin @ h[i])
            eng.add(k)
        eng.work(k)

    def run(self, xy: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
        """Stream a whole series ``(axes, n)`` from a fresh state (tests); ``valid (axes, n)`` optional."""
        xy = np.asarray(xy, dtype=float)
        self.reset()
        out = np.empty_like(xy)
        for k in range(xy.shape[1]):
            out[:, k] = self.step(xy[:, k], None if valid is None else valid[:, k])
        return out


class StreamingAdaptiveLinearForecaster:
    """Per-sample form of ``AdaptiveLinearForecaster.predict`` (module docstring); needs ``lead = 0``.

    The offline linear predictor (``coef (1 + 2 order, 2)``, scaler ``lo, hi``, ``horizon``) and
    its leading ``max_order`` lags and constant adapted on ``objective`` (``residual``: the PID
    loop's residual ``z - T zs`` with regressors ``T z``, ``T = (servo_b, servo_a)`` the
    reference-to-mirror difference equation; ``forecast``: ``z - zs`` on ``z``). :meth:`step`
    at sample ``k`` returns the forecast **of d[k]** (made from ``d`` up to ``k - horizon`` with the
    coefficients in force for target ``k``; NaN for ``k < order - 1 + horizon``), evaluated at
    ``k`` rather than at ``k - horizon``: the same number, and the refit of a block ending at
    target ``J`` may then take ``horizon`` samples (its solution is first used for target ``J + horizon``).
    """

    def __init__(self, coef, lo, hi, horizon: int, max_order: int, settings: AdaptSettings, ts: float,
                 objective: str, servo_b=None, servo_a=None, saturation_feedback: bool = False):
        #: True: every :meth:`step` is followed by :meth:`saturated` (whether a limit acted on the PID servo's
        #: command of either axis at this sample); the targets it touched are left out (``residual`` only)
        self.feedback = bool(saturation_feedback)
        coef = np.asarray(coef, dtype=float)
        self.P = (coef.shape[0] - 1) // 2
        if coef.shape != (1 + 2 * self.P, 2):
            raise ConfigError(f"linear predictor coef: expected shape (1 + 2 order, 2), got {coef.shape}")
        self.c0 = coef[0].tolist()
        # taps of axis ci for predicted axis c, reversed: np.dot(window oldest first, g) is np.convolve's arithmetic
        self.g = [[np.ascontiguousarray(coef[1 + ci :: 2, c][::-1]) for ci in range(2)] for c in range(2)]
        self.lo = np.asarray(lo, dtype=float).reshape(2)
        self.span = np.asarray(hi, dtype=float).reshape(2) - self.lo
        self.h = int(horizon)
        self.pa = min(int(max_order), self.P)
        if self.pa < 1:
            raise ConfigError(f"adaptive.linear.max_order: expected >= 1, got {max_order}")
        if objective not in ("forecast", "residual"):
            raise ConfigError(f"adaptive.linear.objective: expected forecast or residual, got {objective!r}")
        self.objective = objective
        if objective == "residual" and servo_b is None:
            raise ConfigError("adaptive.linear.objective residual: needs the servo's reference-to-mirror filter")
        self.servo = None if servo_b is None else (np.asarray(servo_b, dtype=float), np.asarray(servo_a, dtype=float))
        self.first = self.P - 1 + self.h
        self.dim = 1 + 2 * self.pa
        self.settings = settings
        self.engine = BlockRefits(self.dim, 2, 1, settings, settings.forgetting(ts), self.h)
        self.span_taint = self.first + (MIRROR_MEMORY if objective == "residual" else 0)
        self.reset()

    @property
    def log(self) -> list[dict]:
        return self.engine.log

    @property
    def warmup(self) -> int:
        return self.first

    def reset(self) -> None:
        self.k = -1
        self.z_hist = [_History(self.P + self.h) for _ in range(2)]
        self.r_hist = [_History(self.pa + self.h) for _ in range(2)]
        self.zs_next: deque = deque()  # scaled static forecasts of targets k+1 .. k+h
        if self.objective == "residual":
            self.t_z = [_DF2T(*self.servo) for _ in range(2)]
            self.t_zs = [_DF2T(*self.servo) for _ in range(2)]
        self.taint = _Taint(self.span_taint, 1)
        self.sat = _Taint(MIRROR_MEMORY, 1)  # saturation feedback (either axis: one row uses both)
        self.pending = None
        self.bad_frames: deque = deque()  # samples of invalid frames still inside an adapted window
        self.psi = np.zeros(self.dim)
        self.psi[0] = 1.0
        self.engine.reset()

    def background(self) -> None:
        """Idle-time refit steps (``engine.deferred``; :meth:`BlockRefits.background`)."""
        self.engine.background()

    def step(self, d, valid=None) -> np.ndarray:
        """The forecast of ``d[k]`` (2,) after the frame ``d[k]`` (module docstring); ``valid`` (2,) as the feedforward's."""
        if self.pending is not None:
            raise RuntimeError("StreamingAdaptiveLinearForecaster: saturation feedback on: call saturated() after each step")
        self.k += 1
        k = self.k
        x0, x1 = float(d[0]), float(d[1])
        z = np.array([(x0 - self.lo[0]) / self.span[0], (x1 - self.lo[1]) / self.span[1]])
        for c in range(2):
            self.z_hist[c].push(float(z[c]))
        # the static forecast of d[k + h] (full order), kept until its target
        if k >= self.P - 1:
            wx, wy = self.z_hist[0].window(self.P), self.z_hist[1].window(self.P)
            g = self.g
            s = np.array([self.c0[0] + np.dot(wx, g[0][0]) + np.dot(wy, g[0][1]),
                          self.c0[1] + np.dot(wx, g[1][0]) + np.dot(wy, g[1][1])])
            f = s * self.span + self.lo
            self.zs_next.append((f - self.lo) / self.span)
        zs = self.zs_next.popleft() if k >= self.first else z  # static forecast of d[k] (scaled), d[k] before
        if self.objective == "residual":
            if k == 0:
                for c in range(2):
                    self.t_z[c].start(float(z[c]))
                    self.t_zs[c].start(float(zs[c]))
            zr = [self.t_z[c].step(float(z[c])) for c in range(2)]
            err = [float(z[c]) - self.t_zs[c].step(float(zs[c])) for c in range(2)]
        else:
            zr = z.tolist()
            err = [float(z[0] - zs[0]), float(z[1] - zs[1])]
        for c in range(2):
            self.r_hist[c].push(zr[c])
        eng = self.engine
        eng.begin(k)
        self.taint.mark(k, None if valid is None else [all(valid)])
        if valid is not None and not all(valid):
            self.bad_frames.append(k)
        if k < self.first:
            self.pending = (k, False, None)
            if not self.feedback:
                self._learn(None)
            return np.array([math.nan, math.nan])
        psi = self.psi
        psi[1::2] = self.z_hist[0].lags(self.h, self.pa)
        psi[2::2] = self.z_hist[1].lags(self.h, self.pa)
        bad = self.bad_frames
        while bad and bad[0] < k - self.h - self.pa + 1:
            bad.popleft()
        if bad and bad[0] <= k - self.h:  # the adapted lags read a held frame: the static forecast (held_windows)
            pred = zs * self.span + self.lo
        else:
            pred = (zs + eng.output(0, psi, k)) * self.span + self.lo
        if self.taint.bad(0, k):
            target = None
        else:
            target = (self.r_hist[0].lags(self.h, self.pa), self.r_hist[1].lags(self.h, self.pa), err)  # views
        self.pending = (k, True, target)
        if not self.feedback:
            self._learn(None)
        return pred

    def saturated(self, sat) -> None:
        """Whether a limit acted at this sample on the command of either axis (the PID servo's, following this
        forecast): the targets within ``MIRROR_MEMORY`` samples after it are left out (``AdaptiveLinearPID``)."""
        if self.pending is None:
            raise RuntimeError("StreamingAdaptiveLinearForecaster.saturated: no step to complete")
        self._learn(bool(np.any(sat)))

    def _learn(self, sat) -> None:
        k, learn, target = self.pending
        self.pending = None
        eng = self.engine
        if sat is not None:
            self.sat.mark(k, [not sat])
        if learn:
            rows, targets = eng.row()
            row = rows[0]
            if target is None or (sat is not None and self.sat.bad(0, k)):
                row[:] = 0.0
                targets[0] = 0.0
            else:
                rx, ry, err = target
                row[0] = 1.0
                row[1::2] = rx
                row[2::2] = ry
                targets[0, 0], targets[0, 1] = err
            eng.add(k)
        eng.work(k)

    def run(self, xy: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
        """Forecasts ``(2, n)`` of a whole series from a fresh state (the batch's ``predict``)."""
        xy = np.asarray(xy, dtype=float)
        self.reset()
        out = np.empty_like(xy)
        for k in range(xy.shape[1]):
            out[:, k] = self.step(xy[:, k], None if valid is None else valid[:, k])
        return out

"""Causal adaptation: exponentially-forgetting least squares of a linear-in-parameters model.

One engine (:func:`forgetting_ls`) serves both adaptive controllers. The model is
``y[j] ~ phi[j] . theta`` (``theta (p, m)``: ``m`` targets sharing one regressor row); the
solution after target ``J`` minimises

    sum_{first <= j <= J} lam^(J - j) |y[j] - phi[j] theta|^2              (data, forgotten)
  + lam^(J - first + 1) (N0 / B) (theta - theta0)^T G1 (theta - theta0)   (prior, forgotten)
  + mu tr(R_J) / p |theta - theta0|^2                                     (anchor, persistent)

``lam = exp(-Ts / memory)``; ``G1`` is the Gram matrix of the first ``B`` rows, so the
offline solution ``theta0`` counts as ``N0`` samples with the statistics of the data (scale
free, no training data needed); ``mu`` (relative, like the offline ridge) would keep
directions the recent data do not excite at ``theta0`` (measured: any ``mu >= 1e-6`` only
cost RMS, so the default is 0).

Two update schedules, the same solution at block boundaries (tested):

* ``block`` (default): after every ``B`` targets ``R <- lam^B R + Phi_b^T W Phi_b``, ``r``
  likewise (``W = diag(lam^(J - j))``), one solve, optionally blended with the previous
  solution ``theta <- (1 - g) theta + g theta_ls`` (the CACAO practice). All blocks' Gram
  matrices are batched BLAS calls and all solves one batched LAPACK call.
* ``rls``: recursive least squares, one rank-one update per sample (numba kernel; needs
  ``mu = 0`` and ``g = 1``).

Chosen by measurement (60 s twin minutes with a 175 Hz line from t = 20 s, 64 taps, one
thread, process CPU time): ``block`` with ``B = 256`` costs 0.39-0.48 s per segment (both
axes) and recovers within ~100 ms of the onset; ``rls`` recovers within 3-10 ms but costs
3.0-4.1 s per segment (8-10x) and leaves the same or a slightly larger segment RMS (x/y
gain 0.128/0.128 vs 0.126/0.119 at 175 Hz, 0.187/0.151 vs 0.178/0.141 at 400 Hz). Both agree
at block boundaries to 1e-7 of the command's RMS over the whole minute (no numerical drift),
so the difference is the per-sample filter change itself: the filtered-x model
``G (h_k d) ~ h_k (G d)`` holds less well for a filter that moves every sample.
``blend < 1`` and ``B = 1024`` only slowed recovery (160-490 ms).
In a real loop both fit Ts = 0.244 ms easily (see :func:`cost_per_sample`).

Causality: the solution used at output sample ``k`` depends only on targets
``j <= k - lag`` (``lag >= 1``: it takes effect at least one sample after its last target).
For the feedforward ``lag = ceil(delay / Ts) + 1`` (``d[j]`` is measured at
``k >= j + delay / Ts``); for the linear predictor, ``lag = horizon`` in the forecast's own
index (coefficients available when the forecast is made).

Controllers:

* :class:`AdaptiveFeedforward` (``feedforward_adaptive``): the control-aware FIR, updated on
  the residual the offline filter would leave, ``e[j] = d[j] - sum_i h0[i] (G_model d)[j-L-i]``,
  with regressors ``(G_model d)[j-L-i] - d[0]`` (and a constant): the command is
  ``u[k] = u_static[k] + sum_i dh_k[i] (d[k-L-i] - d[0]) + b_k``. With updates disabled (or
  ``N0 = inf``) ``dh = b = 0`` and ``u`` is the static command exactly.
* :class:`AdaptiveLinearPID` (``linear_adaptive``): the linear predictor's leading
  ``max_order`` lags (and its constant) adapted the same way (the remaining lags stay at
  the offline fit: the cost grows as ``(1 + 2 max_order)^2``, so order 256 would cost ~60
  times order 32), on the static predictor's error or, by default, on the residual of the
  PID loop it feeds (see :class:`AdaptiveLinearForecaster`); it feeds the predictive PID
  exactly as the static ``linear`` forecast does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..config import schema_default
from ..errors import ConfigError
from .controllers import Controller, Loop, PredictivePID, Result
from .safe_refit import RefitLog, RefitSafety, conditioning_ridge, crossfade_correction, refit_events, validate

MODES = ("block", "rls")


# ---------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class AdaptSettings:
    """How one adaptive controller updates (config ``adaptive.feedforward`` / ``adaptive.linear``)."""

    enabled: bool  # False: the offline solution, frozen
    mode: str  # "block" | "rls"
    memory_ms: float  # forgetting time constant: lam = exp(-ts / memory)
    block: int  # targets per refit (block mode; rls: the batch start)
    blend: float  # g in (0, 1]: theta <- (1 - g) theta + g theta_ls
    prior_samples: float  # N0: theta0 as N0 samples of the first block's data (forgotten); inf: frozen
    anchor: float  # mu: persistent pull to theta0, relative to tr(R)/p (block mode)
    # the safe refits (control/safe_refit.py); defaults: the schema's adaptive.feedforward ones
    max_condition: float = schema_default("adaptive.feedforward.max_condition")
    holdout: int = schema_default("adaptive.feedforward.holdout")
    trust: float = schema_default("adaptive.feedforward.trust")
    crossfade: int = schema_default("adaptive.feedforward.crossfade")

    def __post_init__(self):
        key = "adaptive"
        if self.mode not in MODES:
            raise ConfigError(f"{key}.mode: expected one of {MODES}, got {self.mode!r}")
        if not (np.isfinite(self.memory_ms) and self.memory_ms > 0):
            raise ConfigError(f"{key}.memory_ms: expected a positive number, got {self.memory_ms}")
        if int(self.block) != self.block or self.block < 1:
            raise ConfigError(f"{key}.block: expected an integer >= 1, got {self.block}")
        if not 0 < self.blend <= 1:
            raise ConfigError(f"{key}.blend: expected 0 < blend <= 1, got {self.blend}")
        if not self.prior_samples >= 0:
            raise ConfigError(f"{key}.prior_samples: expected >= 0 (or .inf), got {self.prior_samples}")
        if not (np.isfinite(self.anchor) and self.anchor >= 0):
            raise ConfigError(f"{key}.anchor: expected a number >= 0, got {self.anchor}")
        if self.mode == "rls" and (self.blend != 1.0 or self.anchor != 0.0):
            raise ConfigError(f"{key}: mode rls needs blend 1 and anchor 0 (both need a full solve per update)")
        safety = self.safety
        if self.mode == "rls" and (safety.holdout > 0 or math.isfinite(safety.trust) or safety.crossfade > 0):
            raise ConfigError(f"{key}.mode: rls updates every sample, so its updates cannot be validated before they "
                              "act (holdout, trust and crossfade are block-refit steps); use mode block (the default), "
                              "or opt out of the safe refits with holdout 0, trust .inf and crossfade 0 (then only the "
                              "conditioning ridge and the supervisor's guard protect the mirror)")
        safety.check_block(int(self.block))

    @classmethod
    def from_config(cls, d: dict) -> "AdaptSettings":
        """From a config section with every key (defaults come from the schema)."""
        try:
            return cls(enabled=bool(d["enabled"]), mode=str(d["mode"]), memory_ms=float(d["memory_ms"]),
                       block=int(d["block"]), blend=float(d["blend"]), prior_samples=float(d["prior_samples"]),
                       anchor=float(d["anchor"]), max_condition=float(d["max_condition"]), holdout=int(d["holdout"]),
                       trust=float(d["trust"]), crossfade=int(d["crossfade"]))
        except KeyError as exc:
            raise ConfigError(f"adaptive: missing key {exc.args[0]!r} (load the config through config.load_config)") from None

    def forgetting(self, ts: float) -> float:
        """Per-sample forgetting factor ``lam = exp(-ts / memory)``."""
        return math.exp(-float(ts) / (self.memory_ms * 1e-3))

    @property
    def frozen(self) -> bool:
        return (not self.enabled) or math.isinf(self.prior_samples)

    @property
    def safety(self) -> RefitSafety:
        return RefitSafety(float(self.max_condition), int(self.holdout), float(self.trust), int(self.crossfade))


# ---------------------------------------------------------------------------- engine


@dataclass
class Adaptation:
    """What the engine returns: ``output[k] = psi[k] . theta`` with the solution in force at ``k``."""

    output: np.ndarray  # (n, m)
    starts: np.ndarray  # (nb,) first output sample of each solution (starts[0] = 0: theta0)
    thetas: np.ndarray  # (nb, p, m); rls mode: only theta0 and the final solution
    log: RefitLog | None = None  # block mode: what the safe refits did per refit (control/safe_refit.py)


def _solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^-1 b`` for symmetric positive definite ``A`` (upper triangle read): LAPACK Cholesky directly
    (scipy's wrappers cost ~0.1 ms a call, the solve itself ~10 us); least squares if not definite."""
    from scipy.linalg.lapack import dpotrf, dpotrs

    c, info = dpotrf(A, lower=0, clean=0)
    if info == 0:
        x, info = dpotrs(c, b, lower=0)
        if info == 0:
            return x
    full = np.triu(A) + np.triu(A, 1).T
    return np.linalg.lstsq(full, b, rcond=None)[0]


def forgetting_ls(
    rows: Callable[[int, int], tuple[np.ndarray, np.ndarray]],
    out_rows: Callable[[int, int], np.ndarray],
    n: int,
    theta0: np.ndarray,
    settings: AdaptSettings,
    lam: float,
    lag: int,
    first: int = 0,
    cache: "GramCache | None" = None,
    vet: Callable[[np.ndarray], bool] | None = None,
) -> Adaptation:
    """Adapt ``theta`` causally over targets ``first..n-1`` and apply it to the output rows.

    ``rows(j0, j1)`` gives ``(Phi (j1-j0, p), Y (j1-j0, m))`` of targets ``j0..j1-1`` (or
    ``(Phi, Y, w)`` with per-target weights ``w >= 0``: 0 = do not learn from this target);
    ``out_rows(k0, k1)`` gives ``Psi (k1-k0, p)``. The solution after target ``J`` is used
    from output sample ``J + lag`` on (``lag >= 1``). Block mode applies
    ``settings.safety`` (:mod:`~predictive_pointing.control.safe_refit`); rls mode only its
    conditioning ridge, at the batch start. See the module docstring. ``cache``: reuse the block
    Gram matrices of chunks of targets whose rows did not change since a previous call (same numbers).
    ``vet``: a callable ``theta (p, m) -> bool`` a block refit must pass besides the safety steps (the
    feedforward's robust stability downstream, :func:`robust_stability_vet`); a refused one keeps the
    solution in use (``log.vetoed``).
    """
    theta0 = np.asarray(theta0, dtype=float)
    p, m = theta0.shape
    lag, B, n = int(lag), int(settings.block), int(n)
    if lag < 1:
        raise ValueError(f"forgetting_ls: lag must be >= 1 (an update takes effect after its target), got {lag}")
    # full blocks whose solution takes effect inside the series
    nb = max(0, (n - first - lag) // B)
    if settings.frozen or nb < 1:
        return Adaptation(output=out_rows(0, n) @ theta0, starts=np.zeros(1, dtype=np.int64), thetas=theta0[None])
    safety = settings.safety
    V = int(safety.holdout)
    Phi1 = _weighted(rows(first, first + B))[0]
    R0 = (settings.prior_samples / B) * (Phi1.T @ Phi1)  # the prior: theta0 as N0 samples of the first block
    D, d, held = _block_grams(rows, first, nb, B, lam, p, m, holdout=V, cache=cache)
    if settings.mode == "rls":
        decay = lam**B
        R1, r1 = decay * R0 + D[0], decay * (R0 @ theta0) + d[0]
        mu1 = conditioning_ridge(R1[None], safety.max_condition)[0][0]
        R1[np.arange(p), np.arange(p)] += mu1
        return _rls(rows, out_rows, n, theta0, lam, lag, first + B, R1, r1 + mu1 * theta0)
    R, r = _forget_blocks(D, d, R0, R0 @ theta0, lam**B)
    if V:  # the candidates are fitted without the newest V targets of their block
        R -= held[0]
        r -= held[1]
    trace_p = np.trace(R, axis1=1, axis2=2) / p  # (nb,)
    mu = settings.anchor * trace_p
    ridge, cond = conditioning_ridge(R, safety.max_condition)
    mu = mu + ridge
    R[:, np.arange(p), np.arange(p)] += mu[:, None]  # R is not needed after the solve
    theta_ls = _solve_stack(R, r + mu[:, None, None] * theta0[None])
    g = settings.blend
    log = RefitLog.plain(nb)
    log.condition, log.ridge = cond, ridge / np.maximum(trace_p, 1e-300)
    if vet is not None:
        log.vetoed = np.zeros(nb, dtype=bool)
    if V:
        thetas, log.accepted, log.scale, log.error_ratio = validate(theta_ls, theta0, *held, safety.trust, g, vet,
                                                                    log.vetoed)
    elif vet is not None:  # no held-out validation: each refit (blended) only if the vet passes it
        thetas = np.empty_like(theta_ls)
        theta = theta0.copy()
        for b in range(nb):
            trial = (1.0 - g) * theta + g * theta_ls[b]
            if vet(trial):
                theta = trial
            else:
                log.vetoed[b] = True
                log.accepted[b] = False
            thetas[b] = theta
    elif g == 1.0:
        thetas = theta_ls
    else:  # theta_b = (1 - g) theta_{b-1} + g theta_ls_b, from theta0
        thetas = _forget_blocks(g * theta_ls, None, theta0, None, 1.0 - g)[0]  # in place
    starts = np.concatenate([[0], first + B * np.arange(1, nb + 1) - 1 + lag]).astype(np.int64)
    thetas = np.concatenate([theta0[None], thetas])
    F = int(safety.crossfade)
    out = np.empty((n, m))
    out[: starts[1]] = out_rows(0, starts[1]) @ theta0
    per = max(1, _CHUNK_ROWS // B)
    for b0 in range(1, nb, per):  # solutions 1..nb-1: B samples each
        b1 = min(nb, b0 + per)
        Psi = out_rows(starts[b0], starts[b1]).reshape(b1 - b0, B, p)
        ob = Psi @ thetas[b0:b1]
        if F:
            ob[:, :F] += crossfade_correction(Psi, thetas[b0:b1] - thetas[b0 - 1 : b1 - 1], F)
        out[starts[b0] : starts[b1]] = ob.reshape(-1, m)
    last = out_rows(starts[nb], n)
    out[starts[nb] :] = last @ thetas[nb]
    if F:
        f = min(F, last.shape[0])  # the first f samples of the F-sample ramp (causal: not a shorter ramp)
        out[starts[nb] : starts[nb] + f] += crossfade_correction(last[None], (thetas[nb] - thetas[nb - 1])[None], F)[0]
    return Adaptation(output=out, starts=starts, thetas=thetas, log=log)


def _weighted(block):
    """``(Phi, Y)`` of a ``rows`` answer, per-target weights (if given) applied as ``sqrt(w)``."""
    if len(block) == 2:
        return block
    Phi, Y, w = block
    sw = np.sqrt(np.asarray(w, dtype=float))[:, None]
    return Phi * sw, Y * sw


#: rows per chunk of the block computations (bounded memory: ~8 MB for 64 parameters)
_CHUNK_ROWS = 16384


class GramCache:
    """Block Gram matrices of :func:`_block_grams`'s chunks, kept across the runs of one fixed point
    (:func:`fixed_point`): a chunk whose rows did not change is not recomputed (the same numbers).

    ``key(j0, j1)``: a hashable that changes whenever the rows of targets ``j0..j1-1`` do (the
    caller's left-out mask over them); entries not used by the latest run are dropped."""

    def __init__(self, key):
        self.key = key
        self._old, self._new = {}, {}

    def new_run(self) -> None:
        self._old, self._new = self._new, {}

    def get(self, key):
        hit = self._new.get(key)
        if hit is None:
            hit = self._old.get(key)
            if hit is not None:
                self._new[key] = hit
        return hit

    def put(self, key, value) -> None:
        self._new[key] = value


def _block_grams(rows, first: int, nb: int, B: int, lam: float, p: int, m: int, holdout: int = 0,
                 cache: GramCache | None = None):
    """Per block ``b``: ``D_b = Phi_b^T W Phi_b`` ``(nb, p, p)`` and ``d_b = Phi_b^T W Y_b`` ``(nb, p, m)``,
    ``W = diag(lam^(B-1-i))`` (newest row weight 1); batched BLAS over chunks of blocks.

    With ``holdout = V > 0`` also the newest ``V`` rows' share ``(Dv, dv, yy, wsum)``
    (``yy = sum W |Y|^2``, ``wsum`` = their total weight), else ``None``."""
    sw = np.sqrt(lam) ** np.arange(B - 1, -1, -1, dtype=float)
    D = np.empty((nb, p, p))
    d = np.empty((nb, p, m))
    V = int(holdout)
    if V:
        Dv, dv, yy = np.empty((nb, p, p)), np.empty((nb, p, m)), np.empty(nb)
    per = max(1, _CHUNK_ROWS // B)
    for b0 in range(0, nb, per):
        b1 = min(nb, b0 + per)
        key = None if cache is None else cache.key(first + b0 * B, first + b1 * B)
        hit = None if key is None else cache.get(key)
        if hit is not None:
            D[b0:b1], d[b0:b1] = hit[0], hit[1]
            if V:
                Dv[b0:b1], dv[b0:b1], yy[b0:b1] = hit[2], hit[3], hit[4]
            continue
        Phi, Y = _weighted(rows(first + b0 * B, first + b1 * B))
        Ps = Phi.reshape(b1 - b0, B, p) * sw[None, :, None]
        Ys = Y.reshape(b1 - b0, B, m) * sw[None, :, None]
        PsT = Ps.transpose(0, 2, 1)
        if V:  # the block's Gram matrix in two parts (no extra flops): older rows + the newest V
            Pv, Yv = Ps[:, B - V :], Ys[:, B - V :]
            PvT = Pv.transpose(0, 2, 1)
            Dv[b0:b1] = PvT @ Pv
            dv[b0:b1] = PvT @ Yv
            yy[b0:b1] = np.einsum("bij,bij->b", Yv, Yv)
            D[b0:b1] = PsT[:, :, : B - V] @ Ps[:, : B - V]
            D[b0:b1] += Dv[b0:b1]
            d[b0:b1] = PsT[:, :, : B - V] @ Ys[:, : B - V]
            d[b0:b1] += dv[b0:b1]
        else:
            D[b0:b1] = PsT @ Ps
            d[b0:b1] = PsT @ Ys
        if key is not None:
            cache.put(key, (D[b0:b1].copy(), d[b0:b1].copy()) + ((Dv[b0:b1].copy(), dv[b0:b1].copy(), yy[b0:b1].copy())
                                                                  if V else ()))
    held = (Dv, dv, yy, float(np.sum(sw[B - V :] ** 2))) if V else None
    return D, d, held


def _forget_blocks(D, d, R0, r0, decay: float):
    """``R_b = decay R_{b-1} + D_b`` from ``R_0`` (and ``r`` likewise), in place over the blocks."""

    def run(X, X0):
        prev = X0
        for b in range(X.shape[0]):
            X[b] += decay * prev
            prev = X[b]
        return X

    return run(D, R0), (None if d is None else run(d, r0))


def _solve_stack(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A_i^-1 b_i`` for a stack of symmetric positive definite ``A``; least squares where singular."""
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return np.stack([np.linalg.lstsq(Ai, bi, rcond=None)[0] for Ai, bi in zip(A, b)])


def _rls_kernel():
    """The numba per-sample RLS kernel (compiled on first use, cached on disk)."""
    try:
        import numba
    except ImportError:
        raise ConfigError("adaptive: mode rls needs numba (pip install numba); mode block does not") from None

    @numba.njit(cache=True, fastmath=False)
    def kernel(Phi, Y, Psi, lam, lag, j_start, P, theta, out):
        n, p = Psi.shape
        m = Y.shape[1]
        Pphi = np.empty(p)
        gain = np.empty(p)
        for k in range(j_start + lag, n):
            j = k - lag  # newest target this output may use
            phi = Phi[j]
            den = lam
            for a in range(p):
                s = 0.0
                for b in range(p):
                    s += P[a, b] * phi[b]
                Pphi[a] = s
                den += phi[a] * s
            for a in range(p):
                gain[a] = Pphi[a] / den
            for c in range(m):
                err = Y[j, c]
                for a in range(p):
                    err -= phi[a] * theta[a, c]
                for a in range(p):
                    theta[a, c] += gain[a] * err
            inv = 1.0 / lam
            for a in range(p):
                ga = gain[a]
                for b in range(a, p):
                    v = (P[a, b] - ga * Pphi[b]) * inv
                    P[a, b] = v
                    P[b, a] = v
            for c in range(m):
                s = 0.0
                for a in range(p):
                    s += Psi[k, a] * theta[a, c]
                out[k, c] = s
        return theta

    return kernel


_KERNEL = None


def _rls(rows, out_rows, n, theta0, lam, lag, j_start, R, r) -> Adaptation:
    """Per-sample RLS from the batch start ``(R, r)`` after targets ``< j_start``."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = _rls_kernel()
    P = np.linalg.inv(R)
    P = 0.5 * (P + P.T)
    theta = _solve(R, r)
    s0 = j_start - 1 + lag
    out = np.empty((n, theta0.shape[1]))
    out[:s0] = out_rows(0, s0) @ theta0
    out[s0] = out_rows(s0, s0 + 1) @ theta
    Phi, Y = _weighted(rows(0, n))
    Psi = out_rows(0, n)
    theta = _KERNEL(np.ascontiguousarray(Phi), np.ascontiguousarray(Y), np.ascontiguousarray(Psi), float(lam),
                    int(lag), int(j_start), P, np.ascontiguousarray(theta), out)
    return Adaptation(output=out, starts=np.array([0, s0], dtype=np.int64), thetas=np.stack([theta0, theta]))


# ---------------------------------------------------------------------------- feedforward


def target_lag(loop: Loop) -> int:
    """``ceil(delay / Ts)``: ``d[j]`` is measured at ``k >= j + target_lag``."""
    return int(math.ceil(loop.timing.delay_samples - 1e-9))


def _lag_rows(x: np.ndarray, L: int, taps: int) -> np.ndarray:
    from .feedforward import _regressors

    return _regressors(x, L, taps)


#: samples a held frame stays in ``G_model d`` (the 200 Hz / 0.35 mirror's response decays to ~1e-5 by then)
MIRROR_MEMORY = 128


def model_path_frames(loop, axes: int) -> np.ndarray | None:
    """``(axes, n)`` bool: downstream, the frames where the position readback drops out
    (``loop.readback_valid`` False), or None where there are none.

    There ``d_hat = y + G_model v`` holds ``-(G - G_model) v``, the controller's own command through the
    model error, a loop through the adapted filter. The static filter keeps that loop's gain below 1;
    a near-singular adapted one (band-limited, noise-free data) need not: measured, the adaptive
    feedforward ran away to the stroke over a 30 ms readback dropout at a 5 % mirror error (RMS 7.71 vs
    0.11 fault-free, docs/faults.md "Downstream sensing"). So the adaptation neither learns from nor reads
    them (:func:`learnable`); the frames themselves are used (held or bridged only where ``loop.valid``
    says so). Whatever the simulated mirror error, a perfect model included: a controller cannot know
    that its model is right."""
    rb = getattr(loop, "readback_valid", None)
    if (rb is None or np.all(rb) or getattr(loop, "sensing", "upstream") != "downstream"
            or not getattr(loop, "mirror_readback", False)):
        return None
    return ~np.broadcast_to(np.asarray(rb, dtype=bool).reshape(1, -1), (int(axes), np.shape(rb)[-1]))


def learnable(loop, axes: int) -> np.ndarray | None:
    """``(axes, n)`` bool: the frames the adaptive fits may learn from and their corrections may read,
    or None where that is every frame: ``loop.valid`` (the frames to trust, control/faults.py) and not
    :func:`model_path_frames`."""
    valid = getattr(loop, "valid", None)
    ok = None if valid is None or np.all(valid) else np.asarray(valid, dtype=bool)
    mp = model_path_frames(loop, axes)
    if mp is None:
        return ok
    if ok is None:
        return ~mp
    n = min(ok.shape[1], mp.shape[1])
    return ok[:, :n] & ~mp[:, :n]


def learning_signal(xy: np.ndarray, loop, offset: int = 0) -> np.ndarray:
    """``xy`` as the refits read it: each model-path frame (:func:`model_path_frames`) replaced by the
    last frame before it (``xy[:, 0]`` before the first). The refits' regressors pass the signal
    through the model mirror, whose response never quite ends (``MIRROR_MEMORY`` bounds the rows left
    out, not the filter), so without this a refit would still depend on those frames by ~1e-5 of
    them, which a near-singular fit amplifies (measured: the relaxation stalled at 2e-3 x std on
    the band-limited class); with it, not at all. ``xy`` itself where there are none. ``offset``: ``xy``
    is the loop's samples ``offset .. offset + n - 1`` (a bridging span)."""
    mp = model_path_frames(loop, xy.shape[0])
    n = xy.shape[1]
    if mp is None or not mp[:, offset : offset + n].any():
        return xy
    from .faults import hold_last_valid

    ok = ~mp[:, offset : offset + n]
    ok[:, 0] = True
    return hold_last_valid(xy, ok)


def invalid_targets(loop: Loop, shape, span: int):
    """``(axes, n)`` bool: targets whose regressor window (``span`` samples back) holds a frame the
    adaptation may not use (:func:`learnable`); None where every frame is usable."""
    ok = learnable(loop, shape[0])
    if ok is None:
        return None
    return touched(~ok[:, : shape[1]], span)


def held_windows(loop: Loop, shape, lag: int, taps: int, valid=None):
    """``(axes, n)`` bool: output samples ``k`` whose adapted correction reads a frame the adaptation
    may not use (:func:`learnable`, or ``valid``): a regressor window ``k - lag - taps + 1 .. k - lag``.
    There the adaptive controllers use their static output (correction 0). Why: a fit on smooth,
    band-limited, noise-free data is nearly singular (large taps of alternating sign that cancel on
    the data's own subspace); a held frame puts the window off that subspace and the correction
    amplifies it (measured: residual 8128 x the PID's under 20 % dropped frames on the band-limited
    twin, docs/adaptation_safety.md). None where every frame is usable (then nothing changes)."""
    valid = learnable(loop, shape[0]) if valid is None else valid
    if valid is None or np.all(valid):
        return None
    bad = ~np.asarray(valid, dtype=bool)[:, : shape[1]]
    hit = touched(bad, int(taps) - 1)  # a bad frame in j - taps + 1 .. j
    out = np.zeros_like(hit)
    if lag < hit.shape[1]:
        out[:, lag:] = hit[:, : hit.shape[1] - lag]
    return out


def touched(mask: np.ndarray, span: int) -> np.ndarray:
    """``(rows, n)`` bool: samples ``j`` with a True in ``mask[:, j - span : j + 1]`` (causal window)."""
    bad = np.atleast_2d(np.asarray(mask, dtype=bool)).astype(np.int64)
    c = np.concatenate([np.zeros((bad.shape[0], 1), np.int64), np.cumsum(bad, axis=1)], axis=1)
    lo = np.maximum(np.arange(bad.shape[1]) - span, 0)
    return (c[:, 1:] - c[:, lo]) > 0


#: event of the adaptive controllers' saturation feedback (one row per axis where targets were left out)
SATURATED = "saturated targets"


def saturation_feedback(loop: Loop) -> bool:
    """True where the loop's actuator has limits and ``actuator.saturation_feedback`` is on."""
    act = getattr(loop, "actuator", None)
    return act is not None and act.active and bool(act.saturation_feedback)


def fixed_point(run, mask_of, limit: int):
    """The causal answer of a controller whose refits leave out targets its own saturation touched.

    ``run(left_out)`` simulates with the targets ``left_out`` (bool array, or None: none) left
    out of the refits and returns ``(result, saturated)``; ``mask_of(saturated)`` gives the
    targets a limit touched. Iterated from ``None`` until the left-out targets reproduce
    themselves. That fixed point is the causal (sample-by-sample) answer, and it is reached: the
    solution at ``k`` depends on left-out targets ``<= k - lag`` only, so each run fixes the
    answer at least one refit block further (at most ``limit`` runs; typically 2-4).
    Returns ``(result, saturated, left_out, runs)``.
    """
    left = None
    for runs in range(1, int(limit) + 1):
        res, sat = run(left)
        new = mask_of(sat)
        if (left is None and not new.any()) or (left is not None and np.array_equal(new, left)):
            return res, sat, left, runs
        left = new
    raise RuntimeError(f"saturation feedback: no fixed point after {limit} runs (a bug: it must converge)")


def run_limit(settings: AdaptSettings, n: int) -> int:
    """A bound on the runs :func:`fixed_point` needs: each run fixes the answer at least one refit
    block further (one sample in ``rls`` mode, a new solution every sample); twice that, plus 3."""
    per = 1 if settings.mode == "rls" else int(settings.block)
    return 2 * max(1, int(n) // per) + 3


def saturation_event(left, ts: float, axis: str, runs: int) -> list:
    """The event row of one axis's saturation feedback (none where no target was left out)."""
    if left is None or not np.any(left):
        return []
    k = int(np.argmax(left))
    return [{"sample": k, "time_s": k * ts, "event": SATURATED, "axis": axis, "from": "",
             "to": f"{int(np.sum(left))} targets left out ({runs} runs)"}]


#: the closed-loop pole radius an adapted feedforward may give the loop through ``d_hat`` at an assumed mirror
#: where the static filter's loop is inside it (0.999: a mode that decays by e in 1000 samples, 0.24 s at
#: Ts = 0.244 ms)
ROBUST_RADIUS = 0.999


def uncertain_mirrors(f_hz: float, zeta: float, spread_pct: float, ts: float) -> list:
    """The mirrors a loop through ``d_hat`` is checked with: ``f`` at ``1 -+ s`` and ``1 -+ s / 2`` times the
    model's (``zeta`` the model's), and ``zeta`` at ``1 -+ s`` (``f`` the model's), ``s = spread_pct / 100``
    (``control_learning.robust.spread_pct``, the model's assumed error). Six: each costs a root solve a refit."""
    from .mirror import mirror_tf

    s = float(spread_pct) / 100.0
    pairs = [(1 + a * s, 1.0) for a in (-1.0, -0.5, 0.5, 1.0)] + [(1.0, 1 - s), (1.0, 1 + s)]
    return [mirror_tf(f_hz * fa, zeta * za, ts) for fa, za in pairs]


def d_hat_loop(lag: int, mirror, mirror_model):
    """``poly(taps)``: the characteristic polynomial (powers of ``z^-1``) of the downstream loop without a readback,
    ``d_hat = d - (G - G_model) u`` with ``u = z^-lag sum_i taps_i z^-i d_hat`` (an FIR feedforward, ``G`` =
    ``mirror``), as :func:`~.downstream.lti_closed_loop` forms it; its roots are the loop's poles."""
    from .downstream import _add, model_error_polynomials

    b_dg, a_dg = model_error_polynomials(mirror, mirror_model)  # (G - G_model) over ag am
    pad = np.zeros(int(lag))

    def poly(taps):
        return _add(a_dg, np.convolve(np.concatenate([pad, np.asarray(taps, dtype=float)]), b_dg))

    return poly


#: verdicts a memoised vet (:class:`VetMemo`) keeps, least recently used dropped: a minute has ~960 refits an
#: axis, and a downstream time-march reruns its frozen prefix's refits, bit for bit, in every run
VET_MEMO_SIZE = 8192


class VetMemo:
    """A refit vet (``theta -> bool``, a pure function of the candidate) that remembers its verdicts by the
    candidate's bytes: the same decisions, each candidate solved once (``hits``, ``misses`` count)."""

    def __init__(self, vet: Callable[[np.ndarray], bool], size: int = VET_MEMO_SIZE):
        from collections import OrderedDict

        self.vet, self.size, self.memo = vet, int(size), OrderedDict()
        self.hits = self.misses = 0

    def __call__(self, theta) -> bool:
        key = np.ascontiguousarray(theta, dtype=float).tobytes()
        verdict = self.memo.get(key)
        if verdict is not None:
            self.hits += 1
            self.memo.move_to_end(key)
            return verdict
        self.misses += 1
        verdict = self.memo[key] = bool(self.vet(theta))
        if len(self.memo) > self.size:
            self.memo.popitem(last=False)
        return verdict


def memoised_vet(memo: dict, build: Callable[[], Callable], *parts) -> VetMemo:
    """The vet ``build()`` makes, kept in ``memo`` (a controller's) under the bytes of ``parts`` (every array
    or number the vet depends on besides the candidate), with its verdicts (:class:`VetMemo`)."""
    key = tuple(np.ascontiguousarray(x, dtype=float).tobytes() for x in parts)
    vet = memo.get(key)
    if vet is None:
        vet = memo[key] = VetMemo(build())
    return vet


def _mirror_key(*mirrors) -> list:
    """The ``lfilter`` coefficients ``b, a`` of every mirror, in order: parts of a vet's memo key."""
    from .closed_loop import tf_coefficients

    return [c for g in mirrors for c in tf_coefficients(g)]


def robust_stability_vet(h0: np.ndarray, lag: int, one: int, mirror_model, mirrors: list):
    """``vet(theta)`` for :func:`forgetting_ls`: the adapted taps ``h0 + theta[one:, 0]`` keep the loop through
    ``d_hat`` (downstream, no readback; :func:`d_hat_loop`) inside :data:`ROBUST_RADIUS` with every assumed
    mirror (:func:`uncertain_mirrors`) with which the static taps ``h0`` do; a mirror the static filter is
    not robust to sets no condition (the error is beyond the design, whatever adapts). The poles are counted
    by the argument principle on the circle (:mod:`~.closed_loop`: ``circle_spectrum``, ``outside_count``):
    the characteristic polynomial ``a + z^-lag h b`` of mirror ``i`` is ``A_i + H B_i`` there, so a
    candidate costs one FFT of its taps for all mirrors (``A_i``, ``B_i`` computed once).

    Why: on smooth, band-limited, noise-free data the adapted FIR is nearly singular (taps of norm ~5000
    against the static filter's 36, cancelling on the data's own subspace). Upstream that is harmless;
    downstream the command passes the model error back into ``d_hat``, and such taps make that loop
    unstable already at a 2 % mirror error (pole radius 1.00-1.40 in every block, the static filter's
    0.97-0.98; docs/adaptation_safety.md). On the twin the adapted taps stay within 1e-3 of the static
    radius, so nothing is refused there."""
    from .closed_loop import circle_spectrum, outside_count, winding_size
    from .downstream import model_error_polynomials

    h0 = np.asarray(h0, dtype=float)
    lag = int(lag)
    errs = [model_error_polynomials(g, mirror_model) for g in mirrors]  # (b_dg, a_dg) per mirror
    size = max(max(a.size, lag + h0.size + b.size - 1) for b, a in errs)
    n = winding_size(size)
    A = circle_spectrum(np.stack([np.pad(a, (0, size - a.size)) for _, a in errs]), ROBUST_RADIUS, n)
    B = circle_spectrum(np.stack([np.pad(b, (0, size - b.size)) for b, _ in errs]), ROBUST_RADIUS, n)

    def taps_spectrum(h):
        return circle_spectrum(np.concatenate([np.zeros(lag), h]), ROBUST_RADIUS, n)

    keep = np.flatnonzero(outside_count(A + taps_spectrum(h0) * B) == 0)
    A, B = A[keep], B[keep]

    def vet(theta) -> bool:
        h = h0 + np.asarray(theta, dtype=float)[one:, 0]
        return bool(np.all(outside_count(A + taps_spectrum(h) * B) == 0))

    return vet


def predictor_loop_vet(coef: np.ndarray, span: np.ndarray, delay: int, servo, mirror_model, mirrors: list):
    """``vet(theta)`` for the adaptive linear predictor's refits (:class:`AdaptiveLinearForecaster`): the
    predictive PID's loop through ``d_hat`` (downstream, no readback) with the adapted coefficients
    ``coef`` (+ ``theta`` on its leading rows) stays inside :data:`ROBUST_RADIUS` with every assumed mirror
    with which the static ``coef`` does (:func:`robust_stability_vet`'s rule).

    The loop is two-axis: the forecast of axis ``m`` reads both axes' lags (``coef`` row ``1 + 2 l + c``
    multiplies axis ``c`` at lag ``l``, i.e. ``d_hat_c[k - delay - l]``, in min-max scaled units: ``span``
    the scaler's ``hi - lo``), the PID servo follows it (``u = S r``, ``S`` = ``servo``'s reference ->
    command, the model mirror inside), and ``d_hat = d - (G - G_model) u``. With ``M = (c / e) F`` (``c / e
    = (G - G_model) S``, ``F`` the 2 x 2 FIR in physical units) the poles are the roots of
    ``e^2 + e c (F_xx + F_yy) + c^2 (F_xx F_yy - F_xy F_yx)``: on the circle (:func:`robust_stability_vet`)
    the four FIRs' spectra once a candidate, ``e^2``, ``e c``, ``c^2`` once per mirror."""
    from .closed_loop import circle_spectrum, outside_count, winding_size
    from .downstream import model_error_polynomials

    coef = np.asarray(coef, dtype=float)
    span = np.asarray(span, dtype=float)
    b_s, a_s = servo._bu, servo._au
    delay = int(delay)
    terms = []
    for g in mirrors:
        b_dg, a_dg = model_error_polynomials(g, mirror_model)
        c = np.convolve(b_dg, b_s)
        e = np.convolve(a_dg, a_s)
        terms.append((np.convolve(e, e), np.convolve(e, c), np.convolve(c, c)))
    taps = delay + (coef.shape[0] - 1) // 2  # FIR length: delay zeros, then one tap per lag
    size = max(max(ee.size, ec.size + taps - 1, cc.size + 2 * taps - 2) for ee, ec, cc in terms)
    n = winding_size(size)

    def spectra(k):
        return circle_spectrum(np.stack([np.pad(t[k], (0, size - t[k].size)) for t in terms]), ROBUST_RADIUS, n)

    EE, EC, CC = spectra(0), spectra(1), spectra(2)

    def counts(cf):
        f = np.zeros((4, taps))  # F[m][src] in powers of z^-1 (physical units): rows xx, xy, yx, yy
        for row, (m, src) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
            f[row, delay:] = cf[1 + src :: 2, m] * span[m] / span[src]
        S = circle_spectrum(f, ROBUST_RADIUS, n)
        tr, det = S[0] + S[3], S[0] * S[3] - S[1] * S[2]
        return outside_count(EE + EC * tr + CC * det)

    keep = np.flatnonzero(counts(coef) == 0)
    EE, EC, CC = EE[keep], EC[keep], CC[keep]

    def vet(theta) -> bool:
        cf = coef.copy()
        th = np.asarray(theta, dtype=float)
        cf[: th.shape[0]] += th
        return bool(np.all(counts(cf) == 0))

    return vet


class AdaptiveFeedforward(Controller):
    """The control-aware FIR feedforward, adapted online (see the module docstring).

    With an actuator (``loop.actuator``) its command passes through it here, and with
    ``actuator.saturation_feedback`` every refit target whose mirror position a limit touched
    (stroke or slew acting within :data:`MIRROR_MEMORY` samples before it: there the mirror did
    not do what the filtered-x model ``G_model u`` says) is left out of the fits, as an invalid
    frame's targets are; the causal answer by :func:`fixed_point`. ``Result.extra['saturated']``.
    """

    lti = False
    #: handles ``loop.valid`` (refit targets left out) and ``loop.actuator`` (saturation feedback) itself
    fault_aware = True

    def __init__(self, fir, settings: AdaptSettings, intercept: bool, name: str = "feedforward_adaptive",
                 robust: tuple[float, float, float] | None = None):
        self.fir = fir
        self.settings = settings
        self.intercept = bool(intercept)
        self.name = name
        #: ``(f_hz, zeta, spread_pct)``: the model mirror and its assumed error; downstream without a readback
        #: every refit must keep the loop through d_hat stable with the assumed mirrors (:func:`robust_stability_vet`)
        self.robust = robust
        self._vets: dict = {}  # memoised vets (:func:`memoised_vet`): a march reruns the same refits

    @classmethod
    def from_config(cls, fir, cfg: dict) -> "AdaptiveFeedforward":
        """``fir`` adapted with the loaded config's ``adaptive.feedforward`` section; the robust-stability vet
        downstream from ``control.mirror`` and ``control_learning.robust.spread_pct``."""
        m = cfg["control"]["mirror"]
        robust = (float(m["f_hz"]), float(m["zeta"]), float(cfg["control_learning"]["robust"]["spread_pct"]))
        return cls(fir, settings_from_config(cfg, "feedforward"), bool(cfg["adaptive"]["feedforward"]["intercept"]),
                   robust=robust)

    def vets(self, loop: Loop) -> bool:
        """Whether the refits are vetted for robust stability: downstream without a position readback, where
        ``d_hat = y + G_model u`` everywhere (with a readback the model path is not read: :func:`learnable`)."""
        return (self.robust is not None and getattr(loop, "sensing", "upstream") == "downstream"
                and not getattr(loop, "mirror_readback", False))

    def update_lag(self, loop: Loop) -> int:
        """The solution used at ``k`` uses targets up to ``k - update_lag`` (effect one sample later)."""
        return target_lag(loop) + 1

    def lag(self, loop):
        return min(int(self.fir.L), self.update_lag(loop))

    def run(self, xy, loop, done=None) -> Result:
        from .feedforward import mirror_filter

        xy = np.asarray(xy, dtype=float)
        from .controllers import Feedforward

        # the static command as the static feedforward gives it (invalid frames bridged with its own forecast):
        # what this controller falls back to where its correction is blind (held_windows); clean data: xy itself
        seen = Feedforward(self.fir).bridged(xy, loop.valid, loop.mirror_model) if loop.invalid_frames else xy
        u_static = self.fir.command(seen)
        tainted = invalid_targets(loop, xy.shape, int(self.fir.L) + self.fir.taps + MIRROR_MEMORY)
        blind = held_windows(loop, xy.shape, int(self.fir.L), self.fir.taps)
        learn = learning_signal(xy, loop)
        corners = uncertain_mirrors(*self.robust, loop.ts) if self.vets(loop) else None
        act = getattr(loop, "actuator", None)
        feedback = saturation_feedback(loop)
        u = u_static.copy()
        sat = np.zeros(xy.shape, dtype=bool)
        change = np.zeros_like(xy)
        events = []
        for i in range(xy.shape[0]):
            bad = None if tainted is None else tainted[i]
            axis = "xy"[i] if i < 2 else str(i)
            adapt = self._axis(xy[i], u_static[i], i, loop, None if blind is None else blind[i], learn[i], corners)
            if act is None:
                u[i], ad = adapt(bad)
            else:
                a = act.axis(i)

                mask = [bad]
                cache = GramCache(lambda j0, j1: (j0, j1, None if mask[0] is None else mask[0][j0:j1].tobytes()))

                def run(left, bad=bad, a=a, mask=mask, cache=cache, adapt=adapt):
                    mask[0] = left if bad is None else (bad if left is None else bad | left)
                    cache.new_run()
                    ui, adi = adapt(mask[0], cache)
                    v, s = a.apply(ui[None], loop.ts)
                    return (v[0], adi), s[0]

                if feedback:
                    (u[i], ad), sat[i], left, runs = fixed_point(run, lambda s: touched(s, MIRROR_MEMORY)[0],
                                                                 run_limit(self.settings, xy.shape[1]))
                    events += saturation_event(left, loop.ts, axis, runs)
                else:
                    (u[i], ad), sat[i] = run(None)
            if ad.log is not None:
                events += refit_events(ad.log, ad.starts, loop.ts, axis)
            one = 1 if self.intercept else 0
            norms = np.linalg.norm(ad.thetas[:, one:, 0], axis=1) / max(float(np.linalg.norm(self.fir.h[i])), 1e-300)
            ends = np.append(ad.starts[1:], xy.shape[1])
            change[i] = np.repeat(norms, ends - ad.starts)
        extra = {"filter_change": change}
        if act is not None:
            extra["saturated"] = sat.astype(float)
        return Result(command=u, mirror=mirror_filter(u, loop.mirror), events=events_frame(events), extra=extra)

    def _axis(self, d: np.ndarray, u_static: np.ndarray, i: int, loop: Loop, blind: np.ndarray | None = None,
              learn: np.ndarray | None = None, corners: list | None = None):
        """Axis ``i``'s adaptation as a function ``adapt(bad, cache=None) -> (command, Adaptation)``:
        the command before any actuator; ``bad`` (n,) bool: targets left out of the refits (invalid
        frames, saturation), or None; ``cache``: see :class:`GramCache`; ``blind`` (n,) bool: output
        samples whose regressor window holds an invalid (held) frame: the static command there
        (:func:`held_windows`); ``learn`` (n,): the signal the refits read (:func:`learning_signal`;
        None: ``d``); ``corners``: the assumed mirrors of the robust-stability vet (:func:`robust_stability_vet`), or None."""
        from .feedforward import mirror_filter

        n = d.shape[0]
        c = float(d[0])
        L, taps = int(self.fir.L), self.fir.taps
        h0 = self.fir.h[i]
        dl = d if learn is None else learn
        gd = mirror_filter(dl[None, :], loop.mirror_model)[0]
        phi_gd = _lag_rows(gd, L, taps)
        psi_d = _lag_rows(d, L, taps)
        err = dl - phi_gd @ h0  # residual the offline filter leaves (model mirror)
        one = 1 if self.intercept else 0

        def rows(j0, j1, bad=None):
            Phi = np.empty((j1 - j0, taps + one))
            if one:
                Phi[:, 0] = 1.0
            np.subtract(phi_gd[j0:j1], c, out=Phi[:, one:])
            target = err[j0:j1, None]
            if bad is not None and bad[j0:j1].any():  # targets left out (invalid frames, saturation): zero rows
                Phi[bad[j0:j1]] = 0.0
                target = np.where(bad[j0:j1, None], 0.0, target)
            return Phi, target

        def out_rows(k0, k1):
            Psi = np.empty((k1 - k0, taps + one))
            if one:
                Psi[:, 0] = 1.0
            np.subtract(psi_d[k0:k1], c, out=Psi[:, one:])
            return Psi

        vet = None if corners is None else memoised_vet(
            self._vets, lambda: robust_stability_vet(h0, L, one, loop.mirror_model, corners),
            h0, [L, one], *_mirror_key(loop.mirror_model, *corners))

        def adapt(bad, cache=None):
            ad = forgetting_ls(lambda j0, j1: rows(j0, j1, bad), out_rows, n, np.zeros((taps + one, 1)), self.settings,
                               self.settings.forgetting(loop.ts), self.update_lag(loop), first=L + taps, cache=cache,
                               vet=vet)
            du = ad.output[:, 0]
            if blind is not None:
                du = np.where(blind, 0.0, du)
            return u_static + du, ad

        return adapt


# ---------------------------------------------------------------------------- linear predictor


OBJECTIVES = ("forecast", "residual")


class AdaptiveLinearForecaster:
    """The offline :class:`~predictive_pointing.forecast.linear.LinearForecaster`, its leading
    ``max_order`` lags (and constant) adapted by :func:`forgetting_ls` on its own error.

    Same contract as the forecaster (``predict(xy)[:, k]`` from ``xy[:, :k - horizon + 1]``),
    with coefficients that use targets up to ``k - horizon`` only. Objective:

    * ``forecast``: the forecast error ``d[j] - f[j]`` (what the offline fit minimised);
    * ``residual``: the residual the PID loop it feeds would leave, ``d - T f`` with
      ``T = C G / (1 + C G)`` (reference -> mirror): regressors are the ``T``-filtered window
      (filtered-x, like the feedforward). A perfect forecast is not the best reference where
      ``|1 - T|`` exceeds 1 (measured: a 400 Hz line, where even the oracle PID loses to
      the traditional one); this objective optimises what is judged. Needs ``lead = 0``.
    """

    def __init__(self, base, settings: AdaptSettings, max_order: int, ts: float, objective: str):
        if int(max_order) < 1:
            raise ConfigError(f"adaptive.linear.max_order: expected >= 1, got {max_order}")
        if objective not in OBJECTIVES:
            raise ConfigError(f"adaptive.linear.objective: expected one of {OBJECTIVES}, got {objective!r}")
        base._check_fitted()
        self.base = base
        self.settings = settings
        self.max_order = int(max_order)
        self.ts = float(ts)
        self.objective = objective
        self.horizon = int(base.horizon)
        #: ``(f_hz, zeta, spread_pct)``: the model mirror and its assumed error; downstream without a readback
        #: every refit must keep the predictive PID's loop through d_hat stable (:func:`predictor_loop_vet`)
        self.robust: tuple[float, float, float] | None = None
        self._vets: dict = {}  # memoised vets (:func:`memoised_vet`)

    @property
    def order(self) -> int:
        return min(self.max_order, int(self.base.order))

    @property
    def warmup(self) -> int:
        return int(self.base.warmup)

    def predict(self, xy: np.ndarray, servo=None, loop=None, exclude=None, offset: int = 0) -> np.ndarray:
        """Forecasts ``(2, n)``; ``servo`` (the :class:`ServoLoop` fed) is needed for ``objective='residual'``;
        targets whose window saw a frame ``loop.valid`` marks invalid, and those ``exclude`` ``(n,)`` marks
        (saturation, :class:`AdaptiveLinearPID`), are left out of the refits (zero rows), and forecasts whose
        adapted lags read such a frame are the static ones (:func:`held_windows`). ``offset``: ``xy`` is the
        loop's samples ``offset .. offset + n - 1`` (a bridging span), so ``loop.valid`` is read from there."""
        from types import SimpleNamespace

        xy = np.asarray(xy, dtype=np.float64)
        base = self.base
        static = base.predict(xy)
        n, h, p, pa = xy.shape[1], self.horizon, int(base.order), self.order
        first = p - 1 + h
        if n <= first + self.settings.block or self.settings.frozen:
            return static
        z = base.scaler.transform(xy)
        zs = base.scaler.transform(np.where(np.isfinite(static), static, xy))
        xl = xy if loop is None else learning_signal(xy, loop, offset)  # what the refits read (the model path held)
        if xl is xy:
            zl, zsl = z, zs
        else:
            sl = base.predict(xl)
            zl, zsl = base.scaler.transform(xl), base.scaler.transform(np.where(np.isfinite(sl), sl, xl))
        if self.objective == "residual":
            if servo is None:
                raise ConfigError("adaptive.linear.objective residual: the forecaster needs the PID loop it feeds")
            err = (zl - servo.simulate_mirror(zsl)).T  # residual the static reference leaves (scaled)
            zr = servo.simulate_mirror(zl)  # T-filtered channels: regressors of the residual
        else:
            err = (zl - zsl).T  # static forecast error (scaled)
            zr = zl
        dim = 1 + 2 * pa
        views = {id(a): lag_windows(a, pa, h) for a in (z, zr)}

        def design(src, k0, k1):
            Phi = np.zeros((k1 - k0, dim))
            j0 = max(k0, first)
            if k1 > j0:
                w = views[id(src)]
                Phi[j0 - k0 :, 0] = 1.0
                Phi[j0 - k0 :, 1::2] = w[0][j0:k1]
                Phi[j0 - k0 :, 2::2] = w[1][j0:k1]
            return Phi

        span = first + (MIRROR_MEMORY if self.objective == "residual" else 0)  # T-filtered windows hold a frame longer
        ok = None if loop is None else learnable(loop, xy.shape[0])
        valid = None if ok is None else SimpleNamespace(valid=ok[:, offset : offset + n])
        tainted = None if valid is None else invalid_targets(valid, xy.shape, span)  # (bridging forecasts prefixes)
        bad = None if tainted is None else tainted.any(axis=0)  # one row uses both axes' windows
        if exclude is not None:
            ex = np.asarray(exclude, dtype=bool)[:n]
            bad = ex if bad is None else bad | ex

        def rows(j0, j1):
            Phi, target = design(zr, j0, j1), err[j0:j1]
            if bad is not None and bad[j0:j1].any():  # targets that saw an invalid frame: left out (zero rows)
                Phi[bad[j0:j1]] = 0.0
                target = np.where(bad[j0:j1, None], 0.0, target)
            return Phi, target

        vet = None
        if (self.robust is not None and servo is not None and loop is not None
                and getattr(loop, "sensing", "upstream") == "downstream" and not getattr(loop, "mirror_readback", False)):
            lead = int(getattr(getattr(loop, "timing", None), "lead", 0) or 0)
            corners, span_ = uncertain_mirrors(*self.robust, self.ts), base.scaler.hi - base.scaler.lo
            vet = memoised_vet(
                self._vets, lambda: predictor_loop_vet(base.coef, span_, h - lead, servo, loop.mirror_model, corners),
                base.coef, span_, [h - lead], servo._bu, servo._au, *_mirror_key(loop.mirror_model, *corners))
        ad = forgetting_ls(rows, lambda k0, k1: design(z, k0, k1), n, np.zeros((dim, 2)), self.settings,
                           self.settings.forgetting(self.ts), h, first=first, vet=vet)
        self.events = [] if ad.log is None else refit_events(ad.log, ad.starts, self.ts, "both")
        dz = ad.output
        blind = None if valid is None else held_windows(valid, xy.shape, h, pa)
        if blind is not None:  # the static forecast where the adapted lags read a held frame (held_windows)
            dz = np.where(blind.any(axis=0)[:, None], 0.0, dz)
        pred = base.scaler.inverse((zs.T + dz).T)
        pred[:, :first] = np.nan
        return pred


def lag_windows(z: np.ndarray, p: int, h: int) -> list[np.ndarray]:
    """Per channel of ``z (2, n)`` a view ``W (n, p)`` with ``W[j, l] = z[c, j - h - l]``
    (rows ``j >= p - 1 + h`` valid): the linear predictor's design columns without a gather."""
    from numpy.lib.stride_tricks import sliding_window_view

    n = z.shape[1]
    out = []
    for c in range(z.shape[0]):
        pad = np.concatenate([np.zeros(p - 1 + h), z[c]])  # pad: row j starts at pad index j
        out.append(sliding_window_view(pad, p)[:n, ::-1])
    return out


class AdaptiveLinearPID(PredictivePID):
    """The predictive PID on the adaptive linear predictor (``linear_adaptive``).

    With an actuator its PID servo runs with the actuator inside (as every PID), and with
    ``actuator.saturation_feedback`` and the ``residual`` objective (whose regressors and
    targets model the PID-mirror loop as linear, ``T``) every refit target within
    :data:`MIRROR_MEMORY` samples after a sample where a limit acted (either axis: one refit
    row uses both) is left out of the fits; the causal answer by :func:`fixed_point`. The
    ``forecast`` objective models the disturbance only: saturation leaves its targets valid.
    """

    lti = False

    def __init__(self, forecaster: AdaptiveLinearForecaster, warmup: int | None = None,
                 name: str = "linear_adaptive"):
        super().__init__(name, forecaster, warmup=warmup)
        self._servo = self._loop = self._exclude = None

    def reference(self, xy, loop):
        if self._forecast.objective == "residual" and loop.timing.lead != 0:
            raise ConfigError("adaptive.linear.objective residual: needs control.lead 0")
        self._servo, self._loop = loop.servo, loop
        return super().reference(xy, loop)

    def forecast(self, xy):
        span = getattr(self, "_span", None)  # PredictivePID.bridged: xy is the loop's samples span[0]..
        return self._forecast.predict(xy, servo=self._servo, loop=self._loop, exclude=self._exclude,
                                      offset=0 if span is None else int(span[0]))

    def bridged(self, xy: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """As :meth:`PredictivePID.bridged` (a forecast over the span before each gap: a restarted
        adaptation there, with ``loop.valid`` read over the same span), without the saturation mask.
        (Forecasting the whole prefix instead was measured worse: with the ``residual`` objective
        the adapted output is a reference for the PID loop, not a forecast of ``d``, and bridging
        frames with it raised linear_adaptive's RMS over dropped frames 1.6 -> 3.9 on the quick twin.)"""
        keep, self._exclude = self._exclude, None
        try:
            return super().bridged(xy, valid)
        finally:
            self._exclude = keep

    def run(self, xy, loop, done=None) -> Result:
        self._forecast.events = []
        if not (saturation_feedback(loop) and self._forecast.objective == "residual"):
            self._exclude = None
            res = super().run(xy, loop, done)
            res.events = events_frame(self._forecast.events)
            return res

        def run(left):
            self._exclude = left
            self._forecast.events = []
            r = super(AdaptiveLinearPID, self).run(xy, loop, done)
            return (r, self._forecast.events), r.extra["saturated"] > 0

        try:
            (res, events), _sat, left, runs = fixed_point(run, lambda s: touched(s.any(axis=0), MIRROR_MEMORY)[0],
                                                         run_limit(self._forecast.settings, np.shape(xy)[1]))
        finally:
            self._exclude = None
        res.events = events_frame(list(events) + saturation_event(left, loop.ts, "both", runs))
        return res


#: the columns of the adaptive controllers' event tables (after the shared ones)
REFIT_COLUMNS = ["sample", "time_s", "event", "axis", "from", "to", "condition", "ridge", "error_ratio", "scale",
                 "accepted", "rejected", "bounded"]


def events_frame(rows: list):
    """The refit event rows as a table (``None`` when there are none)."""
    if not rows:
        return None
    import pandas as pd

    extra = ["vetoed"] if any("vetoed" in r for r in rows) else []  # (only where a robust-stability vet ran)
    return pd.DataFrame(rows, columns=REFIT_COLUMNS + extra)


# ---------------------------------------------------------------------------- measurement


def sliding_rms(r: np.ndarray, window: int) -> np.ndarray:
    """RMS about the window mean over the last ``window`` samples (``(..., n)``; shorter at the start)."""
    r = np.asarray(r, dtype=float)
    c1 = np.cumsum(r, axis=-1)
    c2 = np.cumsum(r * r, axis=-1)
    n = r.shape[-1]
    lo = np.arange(n) - window
    cnt = np.minimum(np.arange(1, n + 1), window).astype(float)

    def win(c):
        prev = np.where(lo >= 0, np.take(c, np.clip(lo, 0, None), axis=-1), 0.0)
        return c - prev

    mean = win(c1) / cnt
    var = np.maximum(win(c2) / cnt - mean**2, 0.0)
    return np.sqrt(var)


def recovery_time_ms(residual: np.ndarray, reference: np.ndarray, onset: int, ts: float, window_ms: float,
                     hold_ms: float) -> float:
    """Milliseconds from ``onset`` until ``residual``'s sliding RMS is back at or below ``reference``'s.

    Sliding RMS over ``window_ms`` (about the window mean), per axis; recovered at the first
    sample after the first excess from which it stays at or below for ``hold_ms`` (or to the
    end of the series). 0 if it never exceeds after ``onset``; ``inf`` if it never recovers.
    The worse axis counts.
    """
    w = max(int(round(window_ms * 1e-3 / ts)), 2)
    hold = max(int(round(hold_ms * 1e-3 / ts)), 1)
    a = sliding_rms(np.atleast_2d(residual)[:, onset:], w)
    b = sliding_rms(np.atleast_2d(reference)[:, onset:], w)
    worst = 0.0
    for ax in range(a.shape[0]):
        above = a[ax] > b[ax]
        if not above.any():
            continue
        k = int(np.argmax(above))
        while True:
            below = np.flatnonzero(~above[k:])
            if below.size == 0:
                return float("inf")
            k += int(below[0])
            nxt = np.flatnonzero(above[k : k + hold])
            if nxt.size == 0:
                break
            k += int(nxt[0])
        worst = max(worst, k * ts * 1e3)
    return worst


def cost_per_sample(xy: np.ndarray, loop: Loop, controllers, repeats: int = 1) -> dict:
    """CPU seconds per sample (both axes) of each controller's ``run`` on ``xy`` (best of ``repeats``).

    ``controllers`` in run order (requirements first); each is timed on its own, with the
    results of the earlier ones given to it (so a supervisor's time excludes its
    candidates'). Process CPU time, not wall time: on a shared machine it does not count
    other processes' load. For one-thread numbers set ``OPENBLAS_NUM_THREADS=1`` before
    numpy loads (the block BLAS calls are small; they rarely thread anyway).
    """
    xy = np.asarray(xy, dtype=float)
    done, out = {}, {}
    for c in controllers:
        best = float("inf")
        for _ in range(max(int(repeats), 1)):
            t0 = time.process_time()
            res = c.run(xy, loop, done)
            best = min(best, time.process_time() - t0)
        done[c.name] = res
        out[c.name] = best / xy.shape[1]
    return out


# ---------------------------------------------------------------------------- factories


def settings_from_config(cfg: dict, which: str) -> AdaptSettings:
    try:
        section = cfg["adaptive"][which]
    except KeyError:
        raise ConfigError(f"adaptive.{which}: section missing (load the config through config.load_config)") from None
    return AdaptSettings.from_config(section)


def _register():
    from .registry import register

    @register("feedforward_adaptive")
    def _feedforward_adaptive(cfg, art, loop):
        from .registry import FACTORIES

        return AdaptiveFeedforward.from_config(FACTORIES["feedforward"](cfg, art, loop).fir, cfg)

    @register("linear_adaptive")
    def _linear_adaptive(cfg, art, loop):
        from ..forecast.linear import LinearForecaster

        if art.models_dir is None:
            raise ConfigError("controllers: linear_adaptive needs the models folder (linear.npz from the train stage)")
        base = LinearForecaster.load(art.models_dir / "linear.npz")
        if base.horizon != loop.timing.horizon:
            raise ConfigError(f"{art.models_dir / 'linear.npz'}: horizon {base.horizon}, the loop's is {loop.timing.horizon}")
        section = cfg["adaptive"]["linear"]
        f = AdaptiveLinearForecaster(base, settings_from_config(cfg, "linear"), section["max_order"], loop.ts,
                                     section["objective"])
        m = cfg["control"]["mirror"]
        f.robust = (float(m["f_hz"]), float(m["zeta"]), float(cfg["control_learning"]["robust"]["spread_pct"]))
        return AdaptiveLinearPID(f, warmup=max(int(art.warmup), f.warmup))


_register()

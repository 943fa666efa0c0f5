"""The minimum-variance bound: the h-step prediction error of each test minute and axis.

A causal controller here commands ``u[k]`` from the signal up to ``k - L`` (``L =
timing.latency_samples``, the causal contract of every learned controller) and the mirror
(ZOH, strictly proper) moves ``m[k]`` from ``u[k - 1]`` and earlier: the mirror at ``k`` depends
on ``d`` up to ``k - h`` with ``h = L + 1`` (:func:`bound_horizon`). No such controller can leave
a residual ``d - m`` smaller than the error of the best ``h``-step prediction of ``d``. (The
traditional PID reads ``d(k Ts - delay)``, so its own ``h`` is ``floor(delay / Ts) + 1``, smaller:
this bound does not bind it, and it is far above it anyway. The oracle sees the future.)

Estimate (:func:`h_step_rms`): per minute and axis, the least-squares ``h``-step predictor of
order ``p = bound.order`` with an intercept, fitted on the minute itself by the covariance
method (the regressor matrix of the minute's own lags ``d[k - h - j]``, ``j < p``, over exactly
the samples ``tables/segments.csv`` counts, ``k >= valid_from``; before the first sample the
signal is held at ``d[0]``, the controllers' steady start); the bound is the RMS of its
residual about the mean (metrics.rms) and the bound gain that over the raw RMS of the same
samples. Not Yule-Walker / Levinson on the biased autocovariance: its implied window leaks
power into empty bands and overstates the error of band-limited signals several-fold.

Estimation error: in-sample the fit is optimistic by about ``p / N`` of the error variance
(``p / (2 N)`` of the RMS: 0.1 % at p = 512, N = 245k), and an IIR predictor may do better
than order ``p`` (truncation: on the twin 512 -> 1024 lowers the bound by ~1.2 %; docs/lqg_and_bound.md).

Cost: the Gram matrix of the covariance method is computed exactly from one FFT correlation
(its first row) and the recursion ``G[i+1, j+1] = G[i, j] + x[a-1-i] x[a-1-j] - x[b-i] x[b-j]``
(the end corrections), ``O(N log N + p^2)`` instead of ``O(N p^2)``; the residual is one FFT
convolution. Tested against a direct ``numpy.linalg.lstsq`` and the analytic AR(1) error.
"""

from __future__ import annotations

import numpy as np

from .config import schema_default
from .errors import ConfigError, DataError

#: columns of tables/bound.csv
BOUND_COLUMNS = ["segment_id", "axis", "h", "order", "n_samples", "rms_raw", "bound_rms", "bound_gain", "optimism"]
#: relative ridge on the normal equations (keeps a nearly singular Gram solvable; ~1e-12 of the bound)
RIDGE = 1e-12


def bound_horizon(latency_samples: int) -> int:
    """``h = L + 1``: the command's dead time plus the mirror's hold (see the module docstring)."""
    return int(latency_samples) + 1


def _padded(x: np.ndarray, pad: int) -> np.ndarray:
    return np.concatenate([np.full(pad, x[0]), x])


def normal_equations(x: np.ndarray, h: int, order: int, valid_from: int = 0):
    """``(A, r, yy, n)`` of the h-step LS problem with intercept: ``A = Z^T Z``, ``r = Z^T y``, ``yy = y^T y``.

    ``Z = [x[k - h - j] for j < order, 1]``, ``y = x[k]``, ``k = valid_from .. n - 1`` (``x`` held at
    ``x[0]`` before its start). Exact, by the FFT correlation + end-correction recursion.
    """
    from scipy.signal import correlate

    x = np.asarray(x, dtype=float)
    p, h = int(order), int(h)
    P = h + 2 * p
    xp = _padded(x, P)
    a, b = int(valid_from) + P, x.size - 1 + P  # targets t in [a, b] (padded index)
    N = b - a + 1
    a1, b1 = a - h, b - h  # s = t - h
    g0 = correlate(xp[a1 - p + 1 : b1 + 1], xp[a1 : b1 + 1], mode="valid", method="fft")[::-1]
    r = correlate(xp[a - h - p + 1 : b + 1 - h], xp[a : b + 1], mode="valid", method="fft")[::-1]
    head = xp[a1 - 1 - np.arange(p)]
    tail = xp[b1 - np.arange(p)]
    G = np.empty((p, p))
    G[0] = g0
    for i in range(p - 1):
        G[i + 1, i + 1 :] = G[i, i : p - 1] + head[i] * head[i : p - 1] - tail[i] * tail[i : p - 1]
    iu = np.triu_indices(p, 1)
    G[(iu[1], iu[0])] = G[iu]
    c = np.concatenate([[0.0], np.cumsum(xp)])
    S = c[b1 + 1 - np.arange(p)] - c[a1 - np.arange(p)]  # sum_s x[s - j]
    A = np.empty((p + 1, p + 1))
    A[:p, :p] = G
    A[:p, p] = A[p, :p] = S
    A[p, p] = N
    y = xp[a : b + 1]
    return A, np.concatenate([r, [y.sum()]]), float(y @ y), N


def _solve(A: np.ndarray, r: np.ndarray) -> np.ndarray:
    from scipy.linalg import LinAlgError, solve

    B = A.copy()
    p = B.shape[0] - 1
    B[np.diag_indices(p)] += RIDGE * float(np.trace(A[:p, :p])) / max(p, 1)
    try:
        return solve(B, r, assume_a="pos")
    except (LinAlgError, ValueError):
        return np.linalg.lstsq(B, r, rcond=None)[0]


def h_step_residual(x: np.ndarray, h: int, order: int = schema_default("bound.order"), valid_from: int = 0) -> np.ndarray:
    """The in-sample residual ``y - Z beta`` of the LS h-step predictor on samples ``[valid_from:]``."""
    from scipy.signal import fftconvolve

    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise DataError(f"bound: expected one axis (1-D), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise DataError("bound: the signal has NaN / inf")
    p, h = int(order), int(h)
    if p < 1 or h < 1:
        raise ConfigError(f"bound: order and h must be >= 1, got order={order}, h={h}")
    n = x.size
    if n - int(valid_from) < 2 * (p + 1):
        raise DataError(f"bound: {n - int(valid_from)} samples after valid_from={valid_from}, too few for order {p}")
    mu = float(x[int(valid_from):].mean())
    xc = x - mu
    A, r, _, _ = normal_equations(xc, h, p, valid_from)
    beta = _solve(A, r)
    P = h + p
    xp = _padded(xc, P)
    pred = fftconvolve(xp, beta[:p])[: xp.size]  # pred[t] = sum_j beta_j xp[t - j]; needed at t - h
    t = np.arange(int(valid_from), n) + P
    return xp[t] - pred[t - h] - beta[p]


def h_step_rms(x: np.ndarray, h: int, order: int = schema_default("bound.order"), valid_from: int = 0) -> float:
    """The bound: RMS about the mean of :func:`h_step_residual` (metrics.rms)."""
    e = h_step_residual(x, h, order, valid_from)
    return float(np.sqrt(np.mean((e - e.mean()) ** 2)))


def bound_rows(segment_id: str, xy: np.ndarray, valid_from: int, h: int,
               order: int = schema_default("bound.order")) -> list[dict]:
    """The rows of ``tables/bound.csv`` of one segment ``xy (2, n)`` (columns :data:`BOUND_COLUMNS`)."""
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[0] != 2:
        raise DataError(f"segment {segment_id}: expected a (2, n) signal, got {xy.shape}")
    rows = []
    for i, axis in enumerate(("x", "y")):
        seg = xy[i, int(valid_from):]
        raw = float(np.sqrt(np.mean((seg - seg.mean()) ** 2)))
        b = h_step_rms(xy[i], h, order, valid_from)
        rows.append({"segment_id": str(segment_id), "axis": axis, "h": int(h), "order": int(order),
                     "n_samples": int(seg.size), "rms_raw": raw, "bound_rms": b,
                     "bound_gain": b / raw if raw > 0 else float("nan"),
                     "optimism": (int(order) + 1) / seg.size})
    return rows

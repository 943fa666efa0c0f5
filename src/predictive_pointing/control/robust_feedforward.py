"""Robust control-aware feedforward, and the mirror-error sensitivity table of every feedforward variant.

Robustness (DESIGN section 5): the mirror the controller assumes is never exactly the
real one. The robust linear FF minimises the *expected* residual power over mirrors
whose natural frequency and damping are drawn uniformly from ``(1 +- spread)`` times the
model's (:func:`draw_mirrors`): the regressors ``(G_r d)[k - L - j]`` of every drawn mirror
``G_r`` are stacked, i.e. the normal equations are summed over the draws
(:func:`fit_robust_feedforward`). The neural variant trains on the mean residual power
over the same draws (``model.control_train``).

Sensitivity (:func:`sensitivity_table`). Convention: every variant is trained *once*
with the configured mirror model (the deployed situation) and evaluated with a true
mirror whose ``f`` and/or ``zeta`` are off by each percentage (``true = model (1 + e)``).
That differs from ``feedforward.feedforward_sensitivity``, which refits the linear FF
with a wrong model and tests against the nominal mirror: refitting a neural variant per
row would cost a training run each. Both conventions agree to first order (a model off
by ``+e`` is a true mirror off by ``-e/(1+e)``).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ..config import schema_default
from ..errors import ConfigError
from .feedforward import FeedforwardFIR, _regressors, mirror_filter

#: the ``f`` error (%) of :func:`half_loss_check`, the issue's criterion: the mirror model off by
#: 10 % in ``f``, the robust variant should lose at most half of what its nominal counterpart loses
#: (a fixed acceptance criterion, not a config key)
HALF_LOSS_ERROR_PCT = 10.0


def draw_mirrors(f_hz: float, zeta: float, spread_pct: float, n_draws: int,
                 seed: int = schema_default("control_learning.robust.seed")) -> list[tuple[float, float]]:
    """``n_draws`` pairs ``(f, zeta)``, each uniform in ``(1 +- spread_pct / 100)`` times the nominal, independent."""
    if not 0 <= spread_pct < 100:
        raise ConfigError(f"control_learning.robust.spread_pct: expected in [0, 100), got {spread_pct}")
    if int(n_draws) < 1:
        raise ConfigError(f"control_learning.robust.n_draws: expected >= 1, got {n_draws}")
    rng = np.random.default_rng(seed)
    s = spread_pct / 100.0
    fs = f_hz * (1 + rng.uniform(-s, s, int(n_draws)))
    zs = zeta * (1 + rng.uniform(-s, s, int(n_draws)))
    return [(float(f), float(z)) for f, z in zip(fs, zs)]


def _ridge_solve_stacked(phis, y: np.ndarray, ridge: float) -> np.ndarray:
    """``argmin sum_r ||y - Phi_r h||^2 + lam ||h||^2`` without forming the stack.

    Same algebra as ``feedforward._ridge_solve`` on the stacked problem: the stacked
    column means ``mu`` are split off exactly (Sherman-Morrison), each block is centred
    by ``mu`` before its Gram matrix is formed (no cancellation from the beam's offset),
    ``lam = ridge * trace(B) / taps`` of the summed centred Gram matrix ``B``.
    """
    from scipy.linalg import LinAlgError, solve

    phis = list(phis)
    n = sum(p.shape[0] for p in phis)
    taps = phis[0].shape[1]
    mu = sum(p.sum(axis=0) for p in phis) / n
    ybar = float(y.mean())  # every block has the same target
    yc = y - ybar
    B = np.zeros((taps, taps))
    rhs = np.zeros(taps)
    for p in phis:
        pc = p - mu
        B += pc.T @ pc
        rhs += pc.T @ yc
    lam = ridge * float(np.trace(B)) / taps
    B[np.diag_indices(taps)] += lam
    rhs2 = np.column_stack([rhs, mu])
    try:
        sol = solve(B, rhs2, assume_a="pos")
    except (LinAlgError, ValueError):
        sol = np.linalg.lstsq(B, rhs2, rcond=None)[0]
    p_, q = sol[:, 0], sol[:, 1]
    return p_ + q * (n * (ybar - mu @ p_) / (1.0 + n * (mu @ q)))


def fit_robust_feedforward(train_xy: np.ndarray, mirrors, L: int,
                           taps: int = schema_default("control.feedforward.taps"),
                           ridge: float = schema_default("control.feedforward.ridge"),
                           skip: int | None = None) -> FeedforwardFIR:
    """Fit the FIR per axis on the regressors of every mirror in ``mirrors`` (TFs at the data's ts), stacked.

    With one mirror this is exactly ``feedforward.fit_feedforward``.
    """
    xy = np.atleast_2d(np.asarray(train_xy, dtype=float))
    mirrors = list(mirrors)
    if not mirrors:
        raise ConfigError("control_learning.robust.n_draws: no mirror to fit on")
    L, taps = int(L), int(taps)
    if taps < 1 or L < 0 or ridge < 0:
        raise ConfigError(f"robust feedforward: expected taps >= 1, L >= 0, ridge >= 0, got {taps}, {L}, {ridge}")
    skip = L + taps if skip is None else int(skip)
    if xy.shape[1] - skip < 2 * taps:
        raise ConfigError(f"robust feedforward: training series of {xy.shape[1]} samples too short for {taps} taps")
    gds = [mirror_filter(xy, g) for g in mirrors]
    h = np.empty((xy.shape[0], taps))
    for i in range(xy.shape[0]):
        h[i] = _ridge_solve_stacked((_regressors(gd[i], L, taps)[skip:] for gd in gds), xy[i, skip:], ridge)
    return FeedforwardFIR(h=h, L=L, ts=float(mirrors[0].dt), ridge=float(ridge))


def _rms(r: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


def sensitivity_cases(mismatch_pct) -> list[tuple[float, float]]:
    """Rows of the table: matched, ``f`` alone off, ``zeta`` alone off, both off (as the tune stage's)."""
    pcts = [float(p) for p in mismatch_pct if float(p) != 0.0]
    return [(0.0, 0.0)] + [(p, 0.0) for p in pcts] + [(0.0, p) for p in pcts] + [(p, p) for p in pcts]


def sensitivity_table(commands: Mapping[str, np.ndarray], test_xy: np.ndarray, f_hz: float, zeta: float, ts: float,
                      mismatch_pct, valid_from: int = 0, in_range_pct: float | None = None):
    """Residual RMS of each variant's command on ``test_xy`` under true mirrors off by ``mismatch_pct``.

    ``commands``: variant name -> command ``(2, n)`` on ``test_xy`` (each trained once with
    the model mirror ``f_hz, zeta``), or a function of the true mirror returning it (a
    controller that measures the mirror, ``feedforward_identified``). Rows per case and variant: ``variant, f_error_pct,
    zeta_error_pct, f_true_hz, zeta_true, in_range`` (both errors within ``in_range_pct``),
    ``rms_x, rms_y``, ``rms_ratio_x/y`` (vs the same variant's matched row) and
    ``loss_pct_x/y`` (``100 (ratio - 1)``). RMS about the mean from ``valid_from``.
    """
    import pandas as pd

    from .mirror import mirror_tf

    xy = np.asarray(test_xy, dtype=float)
    rows = []
    for fe, ze in sensitivity_cases(mismatch_pct):
        true_g = mirror_tf(f_hz * (1 + fe / 100), zeta * (1 + ze / 100), ts)
        for name, u in commands.items():
            u = u(true_g) if callable(u) else u
            rms = _rms((xy - mirror_filter(np.asarray(u, dtype=float), true_g))[:, valid_from:])
            rows.append({
                "variant": name, "f_error_pct": fe, "zeta_error_pct": ze,
                "f_true_hz": f_hz * (1 + fe / 100), "zeta_true": zeta * (1 + ze / 100),
                "in_range": bool(in_range_pct is not None and max(abs(fe), abs(ze)) <= in_range_pct + 1e-9),
                "rms_x": float(rms[0]), "rms_y": float(rms[1]),
            })
    frame = pd.DataFrame(rows)
    matched = frame[(frame.f_error_pct == 0) & (frame.zeta_error_pct == 0)].set_index("variant")
    for ax in ("x", "y"):
        frame[f"rms_ratio_{ax}"] = frame[f"rms_{ax}"] / frame["variant"].map(matched[f"rms_{ax}"])
        frame[f"loss_pct_{ax}"] = 100.0 * (frame[f"rms_ratio_{ax}"] - 1.0)
    return frame


def half_loss_check(table, robust_of: Mapping[str, str], f_error_pct: float = HALF_LOSS_ERROR_PCT) -> dict:
    """Per robust variant and sign of the ``f`` error: its RMS loss / its nominal counterpart's loss (done when <= 0.5).

    ``robust_of``: robust variant -> non-robust variant. Losses are vs each variant's own
    matched row, mean over both axes; ``f`` alone off by ``+-f_error_pct``.
    """
    out = {}
    for rob, nom in robust_of.items():
        for sign in (-1.0, 1.0):
            fe = sign * f_error_pct
            sel = table[(table.f_error_pct == fe) & (table.zeta_error_pct == 0)].set_index("variant")
            if rob not in sel.index or nom not in sel.index:
                continue
            lr = float(sel.loc[rob, ["loss_pct_x", "loss_pct_y"]].mean())
            ln = float(sel.loc[nom, ["loss_pct_x", "loss_pct_y"]].mean())
            out[f"{rob}@f{fe:+g}%"] = {"robust_loss_pct": lr, "nominal_loss_pct": ln,
                                        "ratio": lr / ln if ln > 0 else float("nan")}
    return out


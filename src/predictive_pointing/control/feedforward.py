"""Control-aware linear feedforward (beyond the paper): an FIR command that predicts and
inverts the mirror in one step, with no PID.

Per axis ``u[k] = sum_{j<taps} h[j] d[k - L - j]`` with ``L = ceil((delay + model_latency)/Ts)``
(the command at ``k`` uses only data measured and processed in time). The mirror is linear,
so ``m = G u = sum_j h[j] (G d)[k - L - j]`` and the residual ``r = d - m`` is linear in
``h``: ``h`` is the ridge-regularised least-squares solution with regressors
``(G d)[k - L - j]`` on the training segment (the filtered-x Wiener / H2 controller of
adaptive optics). The ridge is relative to the regressors' fluctuation energy,
``lambda = ridge * ||Phi - mean(Phi)||_F^2 / taps``, so the beam's absolute offset does not
change the regularisation.

Initial condition, as for the PID loop: the signal is taken as constant at ``d[0]`` before
its first sample, and mirror and FIR start in that steady state, so ``command`` +
``mirror`` reproduce the fitted ``Phi h`` exactly.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..config import schema_default
from ..errors import CheckpointError, ConfigError
from ..io import write_npz
from .closed_loop import _filter, tf_coefficients

FORMAT = "predictive-pointing/feedforward"


def _shift_hold(x: np.ndarray, s: int) -> np.ndarray:
    """``y[k] = x[k - s]`` along the last axis, holding ``x[..., 0]`` before the start."""
    if s <= 0:
        return x.copy()
    n = x.shape[-1]
    y = np.empty_like(x)
    s_ = min(s, n)
    y[..., s_:] = x[..., : n - s_]
    y[..., :s_] = x[..., :1]
    return y


def mirror_filter(x2: np.ndarray, mirror) -> np.ndarray:
    """``G x`` along the last axis of ``x2 (rows, n)``, starting in steady state on ``x2[:, 0]``."""
    b, a = tf_coefficients(mirror)
    return _filter(b, a, np.atleast_2d(np.asarray(x2, dtype=float)), "steady")


def _regressors(gd: np.ndarray, L: int, taps: int) -> np.ndarray:
    """Lag matrix ``Phi[k, j] = gd[k - L - j]`` of one axis (hold ``gd[0]`` before the start); a view."""
    n = gd.shape[0]
    ext = np.concatenate([np.full(L + taps - 1, gd[0]), gd[: max(n - L, 0)]])
    return np.lib.stride_tricks.sliding_window_view(ext, taps)[:n, ::-1]


def _ridge_solve(phi: np.ndarray, y: np.ndarray, ridge: float) -> np.ndarray:
    """``argmin ||y - Phi h||^2 + lam ||h||^2``, ``lam = ridge * ||Phi - mean||_F^2 / taps``.

    The beam's offset makes ``Phi^T Phi`` nearly rank-one-dominated; the column means are
    split off exactly (Sherman-Morrison): with ``Phi = Phi_c + 1 mu^T``, ``B = Phi_c^T Phi_c + lam I``,
    ``p = B^-1 Phi_c^T y_c``, ``q = B^-1 mu``: ``h = p + q n (ybar - mu^T p) / (1 + n mu^T q)``.
    Same solution as the full problem, but only the fluctuations' condition number counts.
    """
    from scipy.linalg import LinAlgError, solve

    n, taps = phi.shape
    mu = phi.mean(axis=0)
    ybar = float(y.mean())
    phic = phi - mu  # (n, taps) copy, centred
    yc = y - ybar
    B = phic.T @ phic
    lam = ridge * float(np.trace(B)) / taps
    B[np.diag_indices(taps)] += lam
    rhs = np.column_stack([phic.T @ yc, mu])
    try:
        sol = solve(B, rhs, assume_a="pos")
    except (LinAlgError, ValueError):
        sol = np.linalg.lstsq(B, rhs, rcond=None)[0]
    p, q = sol[:, 0], sol[:, 1]
    return p + q * (n * (ybar - mu @ p) / (1.0 + n * (mu @ q)))


@dataclass
class FeedforwardFIR:
    """FIR command per axis: ``h`` of shape ``(2, taps)``, dead time ``L`` samples, ``ts`` s."""

    h: np.ndarray
    L: int
    ts: float
    ridge: float = 0.0
    f_hz: float = float("nan")
    zeta: float = float("nan")

    @property
    def taps(self) -> int:
        return int(self.h.shape[1])

    def command(self, xy: np.ndarray) -> np.ndarray:
        """Mirror command ``u (2, n)`` for a signal ``xy (2, n)``."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        delayed = _shift_hold(xy, self.L)
        return np.vstack([_filter(self.h[i], np.ones(1), delayed[i : i + 1], "steady")[0] for i in range(xy.shape[0])])

    def mirror(self, xy: np.ndarray, mirror_tf) -> np.ndarray:
        """Mirror position ``m = G u`` (``mirror_tf`` is the true or assumed mirror)."""
        return mirror_filter(self.command(xy), mirror_tf)

    def residual(self, xy: np.ndarray, mirror_tf) -> np.ndarray:
        """Residual ``d - G u`` on the beam."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        return xy - self.mirror(xy, mirror_tf)

    def save(self, path: str | os.PathLike) -> None:
        write_npz(
            path,
            format=np.array(FORMAT),
            h=self.h.astype(np.float64),
            L=np.int64(self.L),
            ts=np.float64(self.ts),
            ridge=np.float64(self.ridge),
            f_hz=np.float64(self.f_hz),
            zeta=np.float64(self.zeta),
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> "FeedforwardFIR":
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["format"]) != FORMAT:
                    raise CheckpointError(f"{path}: not a feedforward file (format {z['format']})")
                return cls(
                    h=np.asarray(z["h"], dtype=float),
                    L=int(z["L"]),
                    ts=float(z["ts"]),
                    ridge=float(z["ridge"]),
                    f_hz=float(z["f_hz"]),
                    zeta=float(z["zeta"]),
                )
        except (OSError, KeyError, ValueError) as exc:
            raise CheckpointError(f"{path}: not a feedforward file with h, L, ts ({exc})") from None


def fit_feedforward(
    train_xy: np.ndarray,
    mirror_tf,
    L: int,
    taps: int = schema_default("control.feedforward.taps"),
    ridge: float = schema_default("control.feedforward.ridge"),
    skip: int | None = None,
) -> FeedforwardFIR:
    """Fit the FIR per axis by ridge least squares of ``d - Phi h`` on ``train_xy (2, n)``.

    ``skip`` leading rows (default ``L + taps``, where the lag matrix would still reach
    before the first sample) are left out of the fit. The normal equations are solved
    with the column means split off exactly (see :func:`_ridge_solve`), so the beam's
    large mean costs no accuracy.
    """
    xy = np.atleast_2d(np.asarray(train_xy, dtype=float))
    L, taps = int(L), int(taps)
    if L < 0:
        raise ConfigError(f"feedforward: dead time L must be >= 0, got {L}")
    if taps < 1:
        raise ConfigError(f"control.feedforward.taps: expected >= 1, got {taps}")
    if ridge < 0:
        raise ConfigError(f"control.feedforward.ridge: expected >= 0, got {ridge}")
    skip = L + taps if skip is None else int(skip)
    if xy.shape[1] - skip < 2 * taps:
        raise ConfigError(f"feedforward: training series of {xy.shape[1]} samples too short for {taps} taps")
    gd = mirror_filter(xy, mirror_tf)
    h = np.empty((xy.shape[0], taps))
    for i in range(xy.shape[0]):
        h[i] = _ridge_solve(_regressors(gd[i], L, taps)[skip:], xy[i, skip:], ridge)
    return FeedforwardFIR(h=h, L=L, ts=float(mirror_tf.dt), ridge=float(ridge))


def _rms(r: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


def feedforward_sensitivity(
    train_xy: np.ndarray,
    test_xy: np.ndarray,
    f_hz: float,
    zeta: float,
    ts: float,
    L: int,
    taps: int = schema_default("control.feedforward.taps"),
    ridge: float = schema_default("control.feedforward.ridge"),
    mismatch_pct=tuple(schema_default("control.feedforward.mismatch_pct")),
):
    """Sensitivity of the feedforward to an error in the mirror model.

    Fit on ``train_xy`` with a model mirror whose ``f`` and/or ``zeta`` are off by each
    percentage, then simulate ``test_xy`` with the true mirror. Rows: the matched model,
    ``f`` alone off, ``zeta`` alone off, both off by the same percentage. Columns:
    ``f_error_pct, zeta_error_pct, f_model_hz, zeta_model, rms_x, rms_y, rms_ratio_x,
    rms_ratio_y`` (RMS about the mean over ``test_xy`` after the first ``L + taps``
    samples; ratio vs the matched row).
    """
    import pandas as pd

    from .mirror import mirror_tf

    true_g = mirror_tf(f_hz, zeta, ts)
    pcts = [float(p) for p in mismatch_pct if float(p) != 0.0]
    cases = [(0.0, 0.0)] + [(p, 0.0) for p in pcts] + [(0.0, p) for p in pcts] + [(p, p) for p in pcts]
    skip = int(L) + int(taps)
    rows = []
    for fe, ze in cases:
        model_g = mirror_tf(f_hz * (1 + fe / 100), zeta * (1 + ze / 100), ts)
        ff = fit_feedforward(train_xy, model_g, L, taps, ridge)
        rms = _rms(ff.residual(test_xy, true_g)[:, skip:])
        rows.append(
            {
                "f_error_pct": fe,
                "zeta_error_pct": ze,
                "f_model_hz": f_hz * (1 + fe / 100),
                "zeta_model": zeta * (1 + ze / 100),
                "rms_x": float(rms[0]),
                "rms_y": float(rms[1]),
            }
        )
    frame = pd.DataFrame(rows)
    frame["rms_ratio_x"] = frame["rms_x"] / frame["rms_x"].iloc[0]
    frame["rms_ratio_y"] = frame["rms_y"] / frame["rms_y"].iloc[0]
    return frame

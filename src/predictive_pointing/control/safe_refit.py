"""Refits that cannot kick the mirror: the safety steps every adaptive controller applies (issue 18).

Why: on band-limited, noise-free signals (the real recordings' class, and any pre-filtered or
decimated diagnostic) the lag covariance of an adaptive FIR is nearly singular; a block refit
then lands far out in a direction the data barely excite and, the next block, steps the
command by ~100 x the signal's std. Nothing here depends on a noise floor or on the units.

The steps, in order, for each block refit ``b`` of a linear-in-parameters model
``y ~ phi . theta`` (``theta (p, m)``; see :func:`~predictive_pointing.control.adaptive.forgetting_ls`):

1. **conditioning ridge** (:func:`conditioning_ridge`): a pull to the offline solution
   ``theta0`` of strength ``mu = max(0, pmax / max_condition - pmin)``, where ``pmax`` and
   ``pmin`` are the largest and smallest squared Cholesky pivots of the covariance (bounds of
   its extreme eigenvalues, one batched Cholesky for all blocks): zero on well-conditioned
   data, the whole spectrum's scale where it is singular. Scale-free.
2. **held-out fit**: the candidate is fitted on every target except the newest ``holdout`` of
   its block (their Gram matrices are subtracted).
3. **trust region** (in :func:`validate`): the candidate's change ``delta`` from the
   solution in use is scaled so that the change of the predicted output on the held-out
   targets, ``rms(phi delta)``, is at most ``trust`` x the targets' RMS there.
4. **validate before acting** (:func:`validate`): the (scaled) candidate replaces the
   solution in use only if it leaves less squared error on the held-out targets; otherwise
   the old one stays and the refit counts as rejected.
5. **bumpless application** (:func:`crossfade_correction`): over the first ``crossfade``
   output samples after a change, the output moves linearly from the old solution's to the
   new one's, so a change of filter cannot step the command.

Every step uses only targets up to the refit's last one, so causality is that of the engine.
Per-target weights (0 = do not learn from this target) enter through the Gram matrices.

API (reused by other adaptive controllers): :class:`RefitSafety` (settings),
:func:`conditioning_ridge`, :func:`validate`, :func:`crossfade_correction`,
:class:`RefitLog` (what happened per refit) and :func:`refit_events` (event rows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

#: event names of the rows :func:`refit_events` writes (one per notable rejected refit, one summary per axis)
REJECTED = "rejected refit"
SUMMARY = "refits"
#: a rejected refit gets its own event row when it would have multiplied the held-out error by at
#: least this or was scaled by the trust region; every rejection is counted in the summary row.
#: (Once converged, about half of the refits lose to the filter in use by a hair on 64 targets:
#: ~800 rows a minute that say nothing; on band-limited minutes every covariance is singular,
#: which the summary's condition says once.)
NOTABLE_RATIO = 2.0


@dataclass(frozen=True)
class RefitSafety:
    """Settings of the safe refits (config ``adaptive.<which>.max_condition / holdout / trust / crossfade``)."""

    max_condition: float  # cap on the covariance's (pivot-estimated) condition number; inf: no ridge
    holdout: int  # newest targets of each block held out to validate the refit; 0: no validation
    trust: float  # max rms change of the predicted output on the held-out targets, x their rms; inf: none
    crossfade: int  # output samples over which a new solution fades in; 0: a step

    def __post_init__(self):
        if not self.max_condition > 1:
            raise ConfigError(f"adaptive.max_condition: expected > 1 (or .inf), got {self.max_condition}")
        if int(self.holdout) != self.holdout or self.holdout < 0:
            raise ConfigError(f"adaptive.holdout: expected an integer >= 0, got {self.holdout}")
        if not self.trust > 0:
            raise ConfigError(f"adaptive.trust: expected > 0 (or .inf), got {self.trust}")
        if int(self.crossfade) != self.crossfade or self.crossfade < 0:
            raise ConfigError(f"adaptive.crossfade: expected an integer >= 0, got {self.crossfade}")
        if self.holdout == 0 and math.isfinite(self.trust):
            raise ConfigError("adaptive.trust: needs adaptive.holdout > 0 (it is measured on the held-out targets)")

    @classmethod
    def off(cls) -> "RefitSafety":
        """No safety step: the plain forgetting least squares."""
        return cls(max_condition=math.inf, holdout=0, trust=math.inf, crossfade=0)

    def check_block(self, block: int) -> None:
        if self.holdout >= block:
            raise ConfigError(f"adaptive.holdout: expected < block ({block}), got {self.holdout}")
        if self.crossfade > block:
            raise ConfigError(f"adaptive.crossfade: expected <= block ({block}), got {self.crossfade}")


@dataclass
class RefitLog:
    """Per refit (block 1..nb): what the safety steps did."""

    condition: np.ndarray  # pivot estimate of the fitted covariance's condition number (before the ridge)
    ridge: np.ndarray  # mu added (relative: / (trace / p))
    accepted: np.ndarray  # bool: the refit replaced the solution in use
    scale: np.ndarray  # trust-region factor applied to its change (1: unbounded)
    error_ratio: np.ndarray  # held-out squared error, candidate / in use (nan: not validated)
    vetoed: np.ndarray | None = None  # bool: a refit the caller's vet refused (None: no vet)

    @classmethod
    def plain(cls, nb: int) -> "RefitLog":
        one = np.ones(nb)
        return cls(np.full(nb, np.nan), np.zeros(nb), np.ones(nb, dtype=bool), one, np.full(nb, np.nan))


def _pivots(R: np.ndarray) -> np.ndarray | None:
    """Squared Cholesky pivots ``(nb, p)`` of the stack, or None where one is not positive definite."""
    try:
        return np.diagonal(np.linalg.cholesky(R), axis1=1, axis2=2) ** 2
    except np.linalg.LinAlgError:
        return None


def conditioning_ridge(R: np.ndarray, max_condition: float) -> tuple[np.ndarray, np.ndarray]:
    """``(mu, condition)`` per matrix of the stack ``R (nb, p, p)`` (symmetric, positive semi-definite).

    ``condition = pmax / pmin`` from the squared Cholesky pivots (``pmin >= lambda_min`` and
    ``pmax <= lambda_max``, so it underestimates the true condition); ``mu`` makes that
    estimate ``max_condition``: ``(pmax + mu) / (pmin + mu) = max_condition`` where it was
    above. A matrix that is numerically singular (Cholesky fails) first gets
    ``trace / p / max_condition`` (then ``condition = inf``); only that matrix, so a refit
    never depends on a later block (causality; the per-sample form refits one block at a
    time). One batched Cholesky; where it fails, one per matrix.
    """
    R = np.asarray(R, dtype=float)
    nb, p = R.shape[0], R.shape[-1]
    k = float(max_condition)
    piv = _pivots(R)
    base = np.zeros(nb)
    if piv is None:  # some matrix is singular: find which, one at a time
        piv = np.empty((nb, p))
        tr = np.trace(R, axis1=1, axis2=2) / p
        for b in range(nb):
            one = _pivots(R[b : b + 1])
            if one is None:
                base[b] = tr[b] / (k if math.isfinite(k) else 1e12) + 1e-300
                one = _pivots(R[b : b + 1] + base[b] * np.eye(p))
                if one is None:  # pragma: no cover - not even shifted: its eigenvalues
                    ev = np.linalg.eigvalsh(R[b])
                    one = np.array([[ev[-1]] + [max(ev[0], 0.0) + base[b]] * (p - 1)])
            piv[b] = one[0]
    pmax, pmin = piv.max(axis=1), piv.min(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where((base == 0) & (pmin > 0), pmax / pmin, np.inf)
    if not math.isfinite(k):
        return base, cond
    mu = base + np.maximum(0.0, (pmax - k * pmin) / (k - 1.0))
    return mu, cond


def validate(candidates: np.ndarray, theta0: np.ndarray, Dv: np.ndarray, dv: np.ndarray, yy: np.ndarray,
             wsum: float, trust: float, blend: float = 1.0, vet=None,
             vetoed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The solutions in force after each refit, validated on held-out targets.

    ``candidates (nb, p, m)``: the held-out fits; ``Dv (nb, p, p)``, ``dv (nb, p, m)``, ``yy (nb,)``:
    the held-out targets' (weighted) ``Phi^T Phi``, ``Phi^T Y`` and ``sum |Y|^2`` of each block,
    ``wsum`` their total weight. From ``theta0``, per block: ``delta = blend (c_b - theta)``,
    scaled so that ``rms(Phi delta) <= trust rms(Y)`` on the held-out targets; accepted iff
    its held-out squared error is below that of the solution in use and ``vet`` (a callable
    ``theta (p, m) -> bool``, or None) accepts it; ``vetoed (nb,)`` bool, if given, is set where
    the vet refused a refit that the held-out error would have taken.
    Returns ``(thetas (nb, p, m), accepted (nb,), scale (nb,), error_ratio (nb,))``.
    """
    nb, p, m = candidates.shape
    thetas = np.empty_like(candidates)
    accepted = np.zeros(nb, dtype=bool)
    scale = np.ones(nb)
    ratio = np.full(nb, np.nan)
    bound2 = trust * trust if math.isfinite(trust) else math.inf
    w = max(float(wsum), 1e-300)
    # quadratic forms as flat dot products (p m values): the loop costs a few microseconds a block
    C = candidates.reshape(nb, p, m)
    theta = np.array(theta0, dtype=float).reshape(p, m)
    dot = np.vdot
    for b in range(nb):
        D, dd = Dv[b], dv[b]
        delta = blend * (C[b] - theta)
        Dtheta = D @ theta
        Ddelta = D @ delta
        change = dot(delta, Ddelta)  # |Phi delta|^2 on the held-out targets
        target = float(yy[b])
        s = 1.0
        if change > bound2 * target and change > 0:
            s = math.sqrt(bound2 * target / change)
        # error(theta + s delta) - error(theta) = s^2 |Phi delta|^2 - 2 s delta . (Phi^T Y - Phi^T Phi theta)
        gain = dot(delta, dd) - dot(delta, Dtheta)
        err_use = max(target - 2.0 * dot(theta, dd) + dot(theta, Dtheta), 0.0)
        diff = s * s * change - 2.0 * s * gain
        if err_use > 1e-300 * w:
            ratio[b] = (err_use + diff) / err_use
        scale[b] = s
        if diff < 0:
            trial = theta + s * delta
            if vet is None or vet(trial):
                theta = trial
                accepted[b] = True
            elif vetoed is not None:
                vetoed[b] = True
        thetas[b] = theta
    return thetas, accepted, scale, ratio


def crossfade_correction(Psi: np.ndarray, delta: np.ndarray, fade: int) -> np.ndarray:
    """What to add to the outputs ``Psi_b @ theta_b`` of blocks stacked as ``Psi (nb, B, p)`` so that
    their first ``fade`` samples move linearly from the old solution's (``theta_b - delta_b``) to
    the new one's: ``-(1 - a_i) Psi_b[i] delta_b`` with ``a_i = (i + 1) / (fade + 1)``. ``(nb, f, m)``,
    ``f = min(fade, B)``: blocks shorter than ``fade`` (the series' last, cut by its end) get the first
    ``f`` samples of the same ramp, so a sample's output does not depend on where the series ends."""
    f = min(int(fade), Psi.shape[1])
    a = (np.arange(f) + 1.0) / (fade + 1.0)
    return -(1.0 - a)[None, :, None] * (Psi[:, :f] @ delta)


def refit_events(log: RefitLog, starts: np.ndarray, ts: float, axis: str):
    """Event rows (list of dicts) of one axis: one per notable rejected refit (:data:`NOTABLE_RATIO`)
    and a summary row ``refits``.

    ``starts``: the first output sample of each solution (``starts[0] = 0``: the offline one).
    Columns beyond the shared ``sample, time_s, event, axis, from, to``: ``condition``,
    ``ridge`` (relative to trace / p), ``error_ratio``, ``scale``; the summary row carries the
    counts (``accepted``, ``rejected``) and the worst ``condition``.
    """
    rows = []
    st = np.asarray(starts)[1:]
    notable = ~log.accepted & ((log.error_ratio >= NOTABLE_RATIO) | (log.scale < 1))
    for b in np.flatnonzero(notable):
        k = int(st[b])
        rows.append({"sample": k, "time_s": k * ts, "event": REJECTED, "axis": axis, "from": "in use",
                     "to": "in use", "condition": float(log.condition[b]), "ridge": float(log.ridge[b]),
                     "error_ratio": float(log.error_ratio[b]), "scale": float(log.scale[b])})
    nb = len(log.accepted)
    if nb:
        cond = log.condition[~np.isnan(log.condition)]
        rows.append({"sample": int(st[0]), "time_s": int(st[0]) * ts, "event": SUMMARY, "axis": axis,
                     "from": "", "to": "", "condition": float(cond.max()) if cond.size else float("nan"),
                     "ridge": float(np.max(log.ridge)), "accepted": int(log.accepted.sum()),
                     "rejected": int(nb - log.accepted.sum()), "bounded": int((log.scale < 1).sum())})
        if log.vetoed is not None:
            rows[-1]["vetoed"] = int(np.sum(log.vetoed))
    return rows

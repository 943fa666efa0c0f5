"""Safe refits: the conditioning ridge, validation on held-out targets, the trust region, the
crossfade and the event rows, each against a known answer; and in the engine, the held-out fit
against batch least squares and per-target weights against dropped targets."""

import math

import numpy as np
import pytest

from predictive_pointing.control.adaptive import AdaptSettings, forgetting_ls
from predictive_pointing.control.safe_refit import (
    REJECTED,
    SUMMARY,
    RefitLog,
    RefitSafety,
    conditioning_ridge,
    crossfade_correction,
    refit_events,
    validate,
)
from predictive_pointing.errors import ConfigError


def test_ridge_is_zero_on_well_conditioned_data_and_caps_a_singular_one():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 5))
    good = X.T @ X
    v = rng.normal(size=5)
    singular = np.outer(v, v) * 1e3  # rank one
    mu, cond = conditioning_ridge(np.stack([good, good]), 1e8)
    np.testing.assert_array_equal(mu, 0.0)
    L = np.linalg.cholesky(good)
    piv = np.diag(L) ** 2
    assert cond[0] == pytest.approx(piv.max() / piv.min())
    assert cond[0] <= np.linalg.cond(good) * (1 + 1e-9)  # an underestimate of the true condition
    mu, cond = conditioning_ridge(np.stack([good, singular]), 1e4)
    assert np.isinf(cond[1]) and np.isfinite(cond[0])  # only the singular matrix gets the base shift
    # causal: a block's ridge does not depend on the blocks stacked after it
    mu_alone, cond_alone = conditioning_ridge(np.stack([good]), 1e4)
    assert mu[0] == mu_alone[0] and cond[0] == cond_alone[0]
    assert mu[1] > 0 and np.isfinite(np.linalg.cond(singular + mu[1] * np.eye(5)))
    shifted = singular + mu[1] * np.eye(5)
    piv = np.diag(np.linalg.cholesky(shifted)) ** 2
    assert piv.max() / piv.min() <= 1e4 * (1 + 1e-6)
    # scale-free: the relative ridge does not depend on the units
    mu2, _ = conditioning_ridge(np.stack([good, singular]) * 1e6, 1e4)
    np.testing.assert_allclose(mu2, mu * 1e6, rtol=1e-9)


def _held(Phi, Y):
    return Phi.T @ Phi, Phi.T @ Y, float(np.sum(Y * Y))


def test_validate_accepts_a_better_refit_and_rejects_a_worse_one():
    rng = np.random.default_rng(1)
    p, V = 4, 64
    truth = rng.normal(size=(p, 1))
    Phi = rng.normal(size=(V, p))
    Y = Phi @ truth
    D, d, yy = _held(Phi, Y)
    Dv, dv, yyv = np.stack([D, D]), np.stack([d, d]), np.array([yy, yy])
    cands = np.stack([truth, truth + 5.0])  # block 1: right; block 2: worse than the one in use
    thetas, acc, scale, ratio = validate(cands, np.zeros((p, 1)), Dv, dv, yyv, V, math.inf)
    assert acc.tolist() == [True, False]
    np.testing.assert_allclose(thetas[1], truth)  # the old one stays
    assert ratio[0] == pytest.approx(0.0, abs=1e-12) and ratio[1] > 1
    np.testing.assert_array_equal(scale, 1.0)


def test_a_vet_keeps_the_solution_in_use_and_says_so():
    """validate with a vet: a refit the held-out error would take but the vet refuses is not taken
    (vetoed); a vet that passes everything changes nothing."""
    rng = np.random.default_rng(1)
    p, V = 4, 64
    truth = rng.normal(size=(p, 1))
    Phi = rng.normal(size=(V, p))
    D, d, yy = _held(Phi, Phi @ truth)
    Dv, dv, yyv = np.stack([D, D, D]), np.stack([d, d, d]), np.array([yy, yy, yy])
    cands = np.stack([0.5 * truth, truth, truth + 5.0])  # better, better, worse
    plain = validate(cands, np.zeros((p, 1)), Dv, dv, yyv, V, math.inf)
    same = validate(cands, np.zeros((p, 1)), Dv, dv, yyv, V, math.inf, vet=lambda th: True)
    for a, b in zip(plain, same):
        np.testing.assert_array_equal(a, b)
    vetoed = np.zeros(3, bool)
    thetas, acc, _, _ = validate(cands, np.zeros((p, 1)), Dv, dv, yyv, V, math.inf,
                                 vet=lambda th: float(np.linalg.norm(th)) < 0.75 * float(np.linalg.norm(truth)), vetoed=vetoed)
    assert acc.tolist() == [True, False, False] and vetoed.tolist() == [False, True, False]  # the worse one: not vetoed, rejected
    np.testing.assert_allclose(thetas[1], 0.5 * truth)
    np.testing.assert_allclose(thetas[2], 0.5 * truth)


def test_trust_region_bounds_the_predicted_change():
    rng = np.random.default_rng(2)
    p, V = 3, 50
    Phi = rng.normal(size=(V, p))
    Y = Phi @ rng.normal(size=(p, 1))
    D, d, yy = _held(Phi, Y)
    far = np.full((1, p, 1), 100.0)
    thetas, acc, scale, _ = validate(far, np.zeros((p, 1)), D[None], d[None], np.array([yy]), V, 2.0)
    change = Phi @ thetas[0]
    if acc[0]:
        assert np.sqrt(np.mean(change**2)) == pytest.approx(2.0 * np.sqrt(np.mean(Y**2)), rel=1e-9)
    assert scale[0] < 1


def test_crossfade_moves_linearly_from_the_old_to_the_new_output():
    rng = np.random.default_rng(3)
    B, p, F = 10, 3, 4
    Psi = rng.normal(size=(1, B, p))
    old, new = rng.normal(size=(p, 1)), rng.normal(size=(p, 1))
    out = Psi @ new[None]
    out[:, :F] += crossfade_correction(Psi, (new - old)[None], F)
    a = (np.arange(F) + 1) / (F + 1)
    expected = (1 - a)[:, None] * (Psi[0, :F] @ old) + a[:, None] * (Psi[0, :F] @ new)
    np.testing.assert_allclose(out[0, :F], expected)
    np.testing.assert_allclose(out[0, F:], Psi[0, F:] @ new)


def test_events_one_row_per_notable_rejection_and_a_summary():
    log = RefitLog.plain(6)
    log.accepted[[1, 3, 4]] = False
    log.condition = np.array([1e3, 1e9, 2.0, 5.0, 7.0, 3.0])
    log.error_ratio = np.array([0.5, 3.0, 0.9, 2.5, 1.01, 0.8])  # block 4: lost by a hair, only counted
    rows = refit_events(log, np.array([0, 10, 20, 30, 40, 50, 60]), 0.5, "x")
    assert [r["event"] for r in rows] == [REJECTED, REJECTED, SUMMARY]
    assert [r["sample"] for r in rows[:2]] == [20, 40] and rows[0]["time_s"] == 10.0
    assert rows[-1]["accepted"] == 3 and rows[-1]["rejected"] == 3 and rows[-1]["condition"] == 1e9


def test_settings_errors():
    with pytest.raises(ConfigError, match="holdout"):
        RefitSafety(1e8, -1, 3.0, 0)
    with pytest.raises(ConfigError, match="trust"):
        RefitSafety(1e8, 0, 3.0, 0)  # a trust region needs held-out targets
    with pytest.raises(ConfigError, match="max_condition"):
        RefitSafety(1.0, 8, 3.0, 0)
    with pytest.raises(ConfigError, match="holdout"):
        AdaptSettings(True, "block", 500.0, 64, 1.0, 100.0, 0.0, holdout=64)


# ---------------------------------------------------------------------------- in the engine


def _problem(n=1500, p=4, seed=4):
    rng = np.random.default_rng(seed)
    Phi = rng.normal(size=(n, p))
    Y = Phi @ rng.normal(size=(p, 1)) + 0.05 * rng.normal(size=(n, 1))
    return Phi, Y


def _settings(**kw):
    base = dict(enabled=True, mode="block", memory_ms=500.0, block=100, blend=1.0, prior_samples=50.0, anchor=0.0,
                max_condition=math.inf, holdout=0, trust=math.inf, crossfade=0)
    base.update(kw)
    return AdaptSettings(**base)


def test_held_out_refit_is_batch_least_squares_without_the_newest_targets():
    Phi, Y = _problem()
    lam, lag, first, V = 0.995, 2, 10, 20
    s = _settings(holdout=V)
    ad = forgetting_ls(lambda a, b: (Phi[a:b], Y[a:b]), lambda a, b: Phi[a:b], len(Phi), np.zeros((4, 1)), s, lam, lag,
                       first)
    assert ad.log.accepted[:3].all()  # the truth is static: the first refits all help
    G1 = Phi[first : first + 100].T @ Phi[first : first + 100]
    b = 2
    J = ad.starts[b] - lag  # last target of block b
    w = lam ** (J - np.arange(first, J + 1))
    w[-V:] = 0.0  # held out
    X, T = Phi[first : J + 1], Y[first : J + 1]
    prior = lam ** (J - first + 1) * (50.0 / 100) * G1
    expected = np.linalg.solve(X.T @ (w[:, None] * X) + prior, X.T @ (w[:, None] * T))
    np.testing.assert_allclose(ad.thetas[b], expected, rtol=1e-9, atol=1e-12)


def test_zero_weights_drop_targets():
    Phi, Y = _problem(seed=5)
    w = np.ones(len(Phi))
    w[300:420] = 0.0
    Y2 = Y.copy()
    Y2[300:420] += 1e3  # garbage where the weight is 0
    s, lam, lag, first = _settings(), 0.995, 2, 10
    a = forgetting_ls(lambda i, j: (Phi[i:j], Y[i:j], w[i:j]), lambda i, j: Phi[i:j], len(Phi), np.zeros((4, 1)), s,
                      lam, lag, first)
    b = forgetting_ls(lambda i, j: (Phi[i:j], Y2[i:j], w[i:j]), lambda i, j: Phi[i:j], len(Phi), np.zeros((4, 1)), s,
                      lam, lag, first)
    np.testing.assert_allclose(a.output, b.output, rtol=1e-9, atol=1e-9)

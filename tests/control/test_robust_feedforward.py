"""Robust linear feedforward (stacked drawn mirrors) and the sensitivity table of every variant."""

import numpy as np
import pytest

from predictive_pointing.control.feedforward import _regressors, fit_feedforward, mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.robust_feedforward import (
    HALF_LOSS_ERROR_PCT, draw_mirrors, fit_robust_feedforward, half_loss_check, sensitivity_cases, sensitivity_table,
)
from predictive_pointing.errors import ConfigError

from schema_defaults import assert_signature_defaults, keyword_defaults  # noqa: E402 (tests/helpers)

TS = 0.2e-3  # not the default twin's Ts
L = 5


def band_noise(n, seed=0, offset=(40.0, -900.0)):
    """Resonant band-limited noise on large offsets (a twin with other modes and units)."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    out = []
    for f, z in ((37.0, 0.02), (88.0, 0.01)):
        w = 2 * np.pi * f * TS
        r = np.exp(-z * w)
        out.append(lfilter([1.0], [1.0, -2 * r * np.cos(w), r * r], rng.standard_normal(n)))
    xy = np.vstack(out)
    xy /= xy.std(axis=1, keepdims=True)
    return xy + 0.05 * rng.standard_normal(xy.shape) + np.asarray(offset)[:, None]


def test_draws_lie_in_the_range_and_repeat():
    d = draw_mirrors(200.0, 0.35, 10.0, 50, seed=3)
    f, z = np.array(d).T
    assert np.all((f >= 180) & (f <= 220)) and np.all((z >= 0.315) & (z <= 0.385))
    assert d == draw_mirrors(200.0, 0.35, 10.0, 50, seed=3)
    assert f.std() > 5  # actually spread
    with pytest.raises(ConfigError):
        draw_mirrors(200.0, 0.35, 10.0, 0)


def test_one_mirror_is_the_plain_fit():
    xy = band_noise(6000)
    G = mirror_tf(200.0, 0.35, TS)
    np.testing.assert_allclose(fit_robust_feedforward(xy, [G], L, 16, 1e-6).h, fit_feedforward(xy, G, L, 16, 1e-6).h,
                               rtol=1e-8, atol=1e-10)


def test_stacked_normal_equations_equal_explicit_stacked_lstsq():
    xy = band_noise(3000, seed=1, offset=(0.5, -0.3))
    mirrors = [mirror_tf(f, z, TS) for f, z in ((180.0, 0.3), (205.0, 0.36), (222.0, 0.4))]
    taps = 8
    ff = fit_robust_feedforward(xy, mirrors, L, taps, ridge=0.0)
    skip = L + taps
    for i in range(2):
        phi = np.vstack([_regressors(mirror_filter(xy, g)[i], L, taps)[skip:] for g in mirrors])
        y = np.tile(xy[i, skip:], len(mirrors))
        want = np.linalg.lstsq(phi, y, rcond=None)[0]
        np.testing.assert_allclose(ff.h[i], want, rtol=1e-6, atol=1e-8)


def test_robust_fit_minimises_the_mean_residual_over_the_draws():
    """LS optimality on the fitted samples: robust wins on the mean over the draws, nominal on the nominal mirror."""
    xy = band_noise(20000, seed=2)
    f0, z0 = 200.0, 0.35
    G0 = mirror_tf(f0, z0, TS)
    draws = [mirror_tf(f, z, TS) for f, z in draw_mirrors(f0, z0, 20.0, 6, seed=0)]
    nominal = fit_feedforward(xy, G0, L, 32, 0.0)
    robust = fit_robust_feedforward(xy, draws, L, 32, 0.0)
    skip = L + 32

    def power(ff, mirrors):
        return np.mean([np.mean((ff.residual(xy, g)[:, skip:]) ** 2) for g in mirrors])

    assert power(robust, draws) < power(nominal, draws)
    assert power(nominal, [G0]) < power(robust, [G0])
    checks = half_loss_check(
        sensitivity_table({"nominal": nominal.command(xy), "robust": robust.command(xy)}, xy, f0, z0, TS, [-10, 10],
                          valid_from=200), {"robust": "nominal"}, 10.0)
    assert set(checks) == {"robust@f-10%", "robust@f+10%"}
    assert all(v["nominal_loss_pct"] > 0.5 for v in checks.values())  # a 10 % error does cost the nominal one


def test_sensitivity_table_by_hand():
    xy = band_noise(4000, seed=4)
    G = mirror_tf(200.0, 0.35, TS)
    ff = fit_feedforward(xy, G, L, 8, 1e-6)
    u = ff.command(xy)
    table = sensitivity_table({"a": u, "b": 0.5 * u}, xy, 200.0, 0.35, TS, [-20, 10], valid_from=100, in_range_pct=10)
    assert len(table) == 2 * len(sensitivity_cases([-20, 10])) == 2 * 7
    row = table[(table.variant == "a") & (table.f_error_pct == -20) & (table.zeta_error_pct == 0)].iloc[0]
    r = (xy - mirror_filter(u, mirror_tf(160.0, 0.35, TS)))[:, 100:]
    assert row.rms_x == pytest.approx(np.std(r[0]), rel=1e-12)
    matched = table[(table.variant == "a") & (table.f_error_pct == 0) & (table.zeta_error_pct == 0)].iloc[0]
    assert row.rms_ratio_y == pytest.approx(np.std(r[1]) / matched.rms_y, rel=1e-12)
    assert row.loss_pct_x == pytest.approx(100 * (row.rms_ratio_x - 1), rel=1e-12)
    assert not row.in_range
    assert table[(table.f_error_pct == 10) & (table.zeta_error_pct == 10)].in_range.all()


def test_sensitivity_table_runs_mirror_aware_commands_per_true_mirror():
    """A variant given as a function of the true mirror (one that measures it) is run per row."""
    xy = band_noise(3000, seed=5)
    G = mirror_tf(200.0, 0.35, TS)
    u = fit_feedforward(xy, G, L, 8, 1e-6).command(xy)
    seen = []

    def perfect(true_g):  # cancels the signal exactly through whichever mirror is there
        from scipy.signal import lfilter

        from predictive_pointing.control.closed_loop import tf_coefficients

        seen.append(true_g)
        b, a = tf_coefficients(true_g)
        return lfilter(a, np.r_[b[1:], 0.0], xy, axis=1)  # G^-1 one sample ahead: m[k] = d[k-1]

    table = sensitivity_table({"fixed": u, "measured": perfect}, xy, 200.0, 0.35, TS, [-10, 10], valid_from=200)
    assert len(seen) == len(sensitivity_cases([-10, 10]))
    measured = table[table.variant == "measured"]
    fixed = table[table.variant == "fixed"]
    assert measured.loss_pct_x.abs().max() < 1.0 and fixed.loss_pct_x.max() > 1.0


def test_keyword_defaults_are_the_schemas():
    ff = {"taps": "control.feedforward.taps", "ridge": "control.feedforward.ridge"}
    assert_signature_defaults(fit_robust_feedforward, ff, not_config={"skip"})
    assert_signature_defaults(draw_mirrors, {"seed": "control_learning.robust.seed"})
    # no config key: a fixed acceptance criterion, one named constant (also what stage train-control passes)
    assert_signature_defaults(half_loss_check, {}, not_config={"f_error_pct"})
    assert keyword_defaults(half_loss_check)["f_error_pct"] == HALF_LOSS_ERROR_PCT == 10.0

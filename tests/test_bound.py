"""The minimum-variance h-step bound: exact fast Gram, direct least squares, analytic AR(1), validity."""

import numpy as np
import pytest
from scipy.signal import lfilter

from predictive_pointing import bound
from predictive_pointing.errors import ConfigError, DataError

from damped_modes import TS, modes  # noqa: E402 (tests/helpers)
from schema_defaults import assert_signature_defaults  # noqa: E402


def direct(x, h, p, valid_from):
    """The covariance-method LS by building the regressor matrix and numpy.linalg.lstsq."""
    P = h + p
    xp = np.concatenate([np.full(P, x[0]), x])
    t = np.arange(valid_from, x.size) + P
    Z = np.column_stack([xp[t - h - j] for j in range(p)] + [np.ones(t.size)])
    y = xp[t]
    beta = np.linalg.lstsq(Z, y, rcond=None)[0]
    return Z, y, y - Z @ beta


def test_defaults_come_from_the_schema():
    for f in (bound.h_step_rms, bound.h_step_residual):
        assert_signature_defaults(f, {"order": "bound.order"}, not_config={"valid_from"})
    assert_signature_defaults(bound.bound_rows, {"order": "bound.order"})


def test_gram_is_exactly_the_regressor_matrix_product():
    rng = np.random.default_rng(0)
    x = lfilter([1.0], [1.0, -0.9], rng.normal(size=3000)) + 5.0
    for h, p, v in ((3, 7, 40), (1, 1, 0), (5, 16, 0), (2, 12, 500)):
        A, r, yy, n = bound.normal_equations(x, h, p, v)
        Z, y, _ = direct(x, h, p, v)
        assert n == y.size
        np.testing.assert_allclose(A, Z.T @ Z, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(r, Z.T @ y, rtol=1e-12, atol=1e-9)
        assert yy == pytest.approx(float(y @ y), rel=1e-12)


def test_bound_equals_a_direct_lstsq():
    x = modes(4000, 3)[0]
    for h, p, v in ((5, 32, 300), (1, 8, 0)):
        _, _, e = direct(x, h, p, v)
        want = np.sqrt(np.mean((e - e.mean()) ** 2))
        assert bound.h_step_rms(x, h, p, v) == pytest.approx(want, rel=1e-7)


@pytest.mark.parametrize("h", [1, 5])
def test_ar1_h_step_error_is_the_analytic_one(h):
    phi, n = 0.95, 200_000
    x = lfilter([1.0], [1.0, -phi], np.random.default_rng(1).normal(size=n))
    want = np.sqrt((1 - phi ** (2 * h)) / (1 - phi**2))
    assert bound.h_step_rms(x, h, 8, 1000) == pytest.approx(want, rel=0.01)


def test_horizon_is_latency_plus_hold():
    assert bound.bound_horizon(4) == 5


def test_controllers_are_at_or_above_the_bound():
    """The feedforward and the LQG fitted on another minute cannot beat the minute's own LS predictor."""
    from predictive_pointing.control import lqg
    from predictive_pointing.control.feedforward import fit_feedforward, mirror_filter
    from predictive_pointing.control.mirror import mirror_tf

    G = mirror_tf(200.0, 0.35, TS)
    train, test = modes(40000, 0), modes(40000, 1)
    v = 2000
    h = bound.bound_horizon(4)
    ff = fit_feedforward(train, G, 4, taps=64, ridge=1e-6)
    design = lqg.design(train, TS, 4, G, lqg.LQGSettings(nperseg=8192))
    for res in (ff.residual(test, G), test - mirror_filter(design.command(test), G)):
        for i in (0, 1):
            r = res[i, v:]
            assert np.sqrt(np.mean((r - r.mean()) ** 2)) >= bound.h_step_rms(test[i], h, 128, v) * (1 - 1e-3)


def test_rows_and_bad_input():
    xy = modes(5000, 2)
    rows = bound.bound_rows("s1", xy, 200, 5, 16)
    assert [r["axis"] for r in rows] == ["x", "y"] and set(rows[0]) == set(bound.BOUND_COLUMNS)
    seg = xy[0, 200:]
    assert rows[0]["rms_raw"] == pytest.approx(np.sqrt(np.mean((seg - seg.mean()) ** 2)), rel=1e-12)
    assert 0 < rows[0]["bound_gain"] < 1
    with pytest.raises(DataError, match="NaN"):
        bound.h_step_rms(np.full(1000, np.nan), 5, 8)
    with pytest.raises(DataError, match="too few"):
        bound.h_step_rms(np.ones(30), 5, 16)
    with pytest.raises(ConfigError, match="order"):
        bound.h_step_rms(np.ones(3000), 5, 0)

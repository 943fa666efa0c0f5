"""Linear (Wiener) predictor: recovers AR coefficients, predicts a sinusoid, no look-ahead."""

import numpy as np
import pytest

from predictive_pointing.errors import CheckpointError, ConfigError
from predictive_pointing.forecast.linear import LinearForecaster

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)


def test_recovers_ar_coefficients():
    rng = np.random.default_rng(0)
    n = 20000
    x, y = np.zeros(n), np.zeros(n)
    e = rng.standard_normal((2, n))
    for k in range(2, n):
        x[k] = 1.5 * x[k - 1] - 0.75 * x[k - 2] + e[0, k]
        y[k] = 0.9 * y[k - 1] + e[1, k]
    f = LinearForecaster(horizon=1, orders=(2,), ridge=0.0, window=10).fit(np.vstack([x, y]), 1.0)
    c = f.coef  # rows: const, x lag0, y lag0, x lag1, y lag1
    assert f.order == 2 and c.shape == (5, 2)
    np.testing.assert_allclose(c[[1, 3], 0], [1.5, -0.75], atol=0.03)
    np.testing.assert_allclose(c[[2, 4], 0], [0.0, 0.0], atol=0.03)
    np.testing.assert_allclose(c[[1, 2, 3, 4], 1], [0.0, 0.9, 0.0, 0.0], atol=0.03)


def test_predicts_sinusoid_almost_exactly():
    t = np.arange(6000) * 2.44e-4
    xy = np.vstack([np.sin(2 * np.pi * 31 * t), 2 + 0.5 * np.cos(2 * np.pi * 47 * t + 0.3)])
    f = LinearForecaster(horizon=5, orders=(8, 16, 4000), ridge=1e-9, window=200).fit(xy, 2.44e-4)
    assert f.orders == (8, 16)  # capped at the window
    out = f.predict(xy)
    assert f.warmup == f.order - 1 + 5
    assert np.all(np.isnan(out[:, : f.warmup])) and np.all(np.isfinite(out[:, f.warmup :]))
    assert np.max(np.abs(out[:, f.warmup :] - xy[:, f.warmup :])) < 1e-4
    assert f.val_mse.shape == (2,)


def test_no_look_ahead_and_save_load(tmp_path):
    rng = np.random.default_rng(1)
    xy = np.cumsum(rng.standard_normal((2, 3000)), axis=1)
    f = LinearForecaster(horizon=3, orders=(4, 8), window=50).fit(xy, 1.0)
    base = f.predict(xy)
    for cut in (100, 2000):
        alt = xy.copy()
        alt[:, cut:] = 0.0
        np.testing.assert_array_equal(f.predict(alt)[:, : cut + 3], base[:, : cut + 3])
    f.save(tmp_path / "linear.npz")
    g = LinearForecaster.load(tmp_path / "linear.npz")
    assert g.order == f.order and g.horizon == 3
    np.testing.assert_array_equal(g.predict(xy), base)


def test_errors(tmp_path):
    with pytest.raises(ConfigError):
        LinearForecaster(horizon=5, orders=(300,), window=200)
    with pytest.raises(CheckpointError, match="not found"):
        LinearForecaster.load(tmp_path / "none.npz")
    (tmp_path / "bad.npz").write_bytes(b"xx")
    with pytest.raises(CheckpointError, match="bad.npz"):
        LinearForecaster.load(tmp_path / "bad.npz")
    with pytest.raises(RuntimeError):
        LinearForecaster(horizon=5).predict(np.zeros((2, 10)))


def test_keyword_defaults_are_the_schemas():
    keys = {"orders": "linear.orders", "ridge": "linear.ridge", "window": "model.window",
            "val_fraction": "model.val_fraction"}
    assert_signature_defaults(LinearForecaster, keys)

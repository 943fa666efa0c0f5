"""Persistence: f[k] = xy[k - horizon], no look-ahead."""

import numpy as np

from predictive_pointing.forecast.persistence import PersistenceForecaster


def test_values_and_warmup():
    xy = np.arange(20.0).reshape(2, 10)
    f = PersistenceForecaster(3).fit(xy, 1.0)
    out = f.predict(xy)
    assert f.warmup == 3 and np.all(np.isnan(out[:, :3]))
    np.testing.assert_array_equal(out[:, 3:], xy[:, :7])
    assert np.all(np.isnan(f.predict(xy[:, :2])))


def test_no_look_ahead():
    rng = np.random.default_rng(0)
    xy = rng.standard_normal((2, 100))
    f = PersistenceForecaster(5)
    base = f.predict(xy)
    for cut in (10, 50, 99):
        alt = xy.copy()
        alt[:, cut:] += 100.0
        np.testing.assert_array_equal(f.predict(alt)[:, : cut + 5], base[:, : cut + 5])

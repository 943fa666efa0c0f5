"""Oracle: the true future (it looks ahead on purpose)."""

import numpy as np

from predictive_pointing.forecast.oracle import OracleForecaster


def test_oracle_is_the_series():
    xy = np.random.default_rng(0).standard_normal((2, 50))
    f = OracleForecaster(5).fit(xy, 1.0)
    out = f.predict(xy)
    assert f.warmup == 0 and f.name == "oracle"
    np.testing.assert_array_equal(out, xy)
    out[0, 0] = 99.0
    assert xy[0, 0] != 99.0  # a copy, not a view

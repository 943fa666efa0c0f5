"""PID transfer function equals eq. (1) applied by hand."""

import control as ct
import numpy as np
import pytest
from scipy.signal import lfilter

from predictive_pointing.control.closed_loop import tf_coefficients
from predictive_pointing.control.pid import PIDGains, pid_coefficients, pid_tf
from predictive_pointing.errors import ConfigError

TS = 0.244e-3


def eq1(e, g, ts):
    prev = np.concatenate([[0.0], e[:-1]])
    return g.kp * e + g.ki * np.cumsum(e) + g.kd * (e - prev) / ts


@pytest.mark.parametrize("g", [PIDGains(0.5, 0.05, 0.0), PIDGains(0.3, 1.2, 2e-4), PIDGains(0.0, 0.1, 1e-5)])
def test_pid_tf_is_eq1(g):
    e = np.random.default_rng(1).normal(size=500)
    C = pid_tf(g, TS)
    assert C.dt == TS
    b, a = tf_coefficients(C)
    np.testing.assert_allclose(lfilter(b, a, e), eq1(e, g, TS), rtol=1e-10, atol=1e-10)
    resp = ct.forced_response(C, T=np.arange(e.size) * TS, U=e)
    np.testing.assert_allclose(np.ravel(resp.outputs), eq1(e, g, TS), rtol=1e-9, atol=1e-9)


def test_coefficients_known():
    b, a = pid_coefficients(PIDGains(1.0, 2.0, 3.0), 0.5)
    np.testing.assert_allclose(b, [1 + 2 + 6, -1 - 12, 6])
    np.testing.assert_allclose(a, [1, -1, 0])


def test_gains_dict_roundtrip_and_validation():
    g = PIDGains(0.4, 0.02, 1e-5)
    assert PIDGains.from_dict(g.to_dict()) == g
    assert PIDGains.from_dict({"kp": 1, "ki": 2}).kd == 0.0
    with pytest.raises(ConfigError, match="control.pid.kp"):
        PIDGains(float("nan"), 0.1)

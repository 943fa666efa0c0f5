"""PID transfer function equals eq. (1) applied by hand."""

import control as ct
import numpy as np
import pytest
from scipy.signal import lfilter

from predictive_pointing.control.closed_loop import DiscreteTF, tf_coefficients
from predictive_pointing.control.pid import PIDGains, pid_coefficients, pid_discrete, pid_tf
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


@pytest.mark.parametrize("g", [PIDGains(0.5, 0.05, 0.0), PIDGains(0.3, 1.2, 2e-4), PIDGains(0.0, 0.1, 1e-5)])
def test_pid_discrete_holds_the_coefficients_of_pid_tf(g):
    C = pid_discrete(g, TS)
    assert isinstance(C, DiscreteTF) and C.dt == TS
    b, a = pid_coefficients(g, TS)
    ref = ct.tf(b, a, TS)
    for x, y in ((C.num[0][0], ref.num[0][0]), (C.den[0][0], ref.den[0][0])):
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
    assert all(np.array_equal(x, y) for x, y in zip(tf_coefficients(C), tf_coefficients(pid_tf(g, TS))))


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


def test_servo_steps_without_limits_continue_the_lti_loop_exactly():
    """From any sample on, the explicit loop (integrator written out) continues ServoLoop's lfilter result."""
    from predictive_pointing.control import mirror_tf
    from predictive_pointing.control.closed_loop import ServoLoop, tf_coefficients
    from predictive_pointing.control.pid import servo_steps

    ts = 0.244e-3
    g, G = PIDGains(0.5, 0.2, 2e-4), mirror_tf(200.0, 0.35, ts)
    ref = 3 + np.sin(2 * np.pi * 23 * np.arange(3000) * ts)
    m, u = ServoLoop(G, pid_tf(g, ts)).simulate(ref)
    bg, ag = tf_coefficients(G)
    for k0 in (0, 1, 1700):
        mm, uu, vv, sat, k1 = servo_steps(ref, m, u, u, k0, g, ts, bg, ag, -np.inf, np.inf, 0.0, np.inf, True, None)
        assert k1 == ref.size and not sat.any()
        np.testing.assert_allclose(mm, m[k0:], atol=1e-10)
        np.testing.assert_allclose(uu, u[k0:], atol=1e-10)


def test_clamping_freezes_the_integrator_while_the_command_is_on_a_limit():
    """A constant reference beyond the stroke: with clamping the command stays Kp e + I (I frozen at the
    limit), without it the integrator winds up without bound."""
    from predictive_pointing.control import mirror_tf
    from predictive_pointing.control.closed_loop import tf_coefficients
    from predictive_pointing.control.pid import servo_steps

    ts = 0.244e-3
    g, G = PIDGains(0.5, 0.2, 0.0), mirror_tf(200.0, 0.35, ts)
    ref = np.r_[np.zeros(10), np.full(2000, 5.0)]
    bg, ag = tf_coefficients(G)
    z = np.zeros_like(ref)
    out = {}
    for aw in (True, False):
        m, u, v, sat, _ = servo_steps(ref, z, z, z, 0, g, ts, bg, ag, -1.0, 1.0, 0.0, np.inf, aw, None)
        assert sat[20:].all() and np.allclose(v[20:], 1.0)
        out[aw] = u
    e = ref[-1] - 1.0
    assert out[True][-1] < g.kp * e + 2.0  # the integrator stopped near the limit
    assert out[False][-1] > 0.5 * g.ki * e * 1900  # wound up: Ki e per sample

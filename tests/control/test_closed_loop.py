"""Servo loop: lfilter on the closed loop equals the per-sample loop; stability, margins, start."""

import control as ct
import numpy as np
import pytest

from predictive_pointing.control.closed_loop import ServoLoop, servo_loop, tf_coefficients
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains, pid_tf
from predictive_pointing.errors import ConfigError

TS = 0.244e-3
G = mirror_tf(200.0, 0.35, TS)
NAIVE = PIDGains(0.5, 0.05, 0.0)
BRISK = PIDGains(0.3, 1.5, 1.5e-3)


def rel_err(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("gains", [NAIVE, BRISK])
@pytest.mark.parametrize("initial", ["steady", "rest"])
def test_transfer_function_equals_per_sample_loop(gains, initial):
    loop = servo_loop(G, gains)
    ref = 100.0 + np.cumsum(np.random.default_rng(2).normal(size=(2, 2000)), axis=1)
    m, u = loop.simulate(ref, initial=initial)
    m2, u2 = loop.simulate_loop(ref, initial=initial)
    assert m.shape == ref.shape
    assert rel_err(m, m2) < 1e-9 and rel_err(u, u2) < 1e-9


def test_numerator_padding_matches_python_control():
    loop = servo_loop(G, BRISK)
    T, U = loop.closed_loop()
    b, a = tf_coefficients(T)
    assert b.size == a.size and b[0] == 0.0  # strictly proper: padded, no feed-through
    ref = np.random.default_rng(3).normal(size=400)
    t = np.arange(ref.size) * TS
    m, u = loop.simulate(ref, initial="rest")
    np.testing.assert_allclose(m, np.ravel(ct.forced_response(T, T=t, U=ref).outputs), atol=1e-10)
    np.testing.assert_allclose(u, np.ravel(ct.forced_response(U, T=t, U=ref).outputs), atol=1e-9)


def test_mirror_padding():
    b, a = tf_coefficients(G)
    assert b.size == 3 and b[0] == 0.0 and a[0] == 1.0


def test_steady_start_on_constant_reference():
    loop = servo_loop(G, BRISK)
    ref = np.full(300, 523.0)
    m, u = loop.simulate(ref)
    np.testing.assert_allclose(m, 523.0, rtol=1e-12)
    np.testing.assert_allclose(u, 523.0, rtol=1e-12)
    m_rest, _ = loop.simulate(ref, initial="rest")
    assert m_rest[0] == 0.0 and m_rest[-1] == pytest.approx(523.0, rel=1e-3)
    np.testing.assert_allclose(loop.simulate_mirror(ref), m)


def test_tracks_slow_reference_in_steady_state():
    loop = servo_loop(G, BRISK)
    t = np.arange(40000) * TS
    ref = np.sin(2 * np.pi * 1.0 * t)
    m, _ = loop.simulate(ref)
    assert np.max(np.abs(m - ref)[4000:]) < 1e-2


@pytest.mark.filterwarnings("ignore:stability_margins")
def test_stability_and_margins():
    loop = servo_loop(G, NAIVE)
    assert loop.is_stable()
    mg = loop.margins()
    gm, pm, sm, wpc, wgc, _ = ct.stability_margins(pid_tf(NAIVE, TS) * G)
    assert mg["gain_margin"] == pytest.approx(gm, rel=1e-6)
    assert mg["phase_margin_deg"] == pytest.approx(pm, rel=1e-6)
    assert mg["gain_margin_db"] == pytest.approx(20 * np.log10(gm))
    assert mg["crossover_hz"] == pytest.approx(wgc / (2 * np.pi))
    # scaling the controller by its gain margin puts a closed-loop pole on the unit circle
    k = mg["gain_margin"]
    edge = ServoLoop(G, pid_tf(PIDGains(NAIVE.kp * k, NAIVE.ki * k, 0.0), TS))
    assert edge.max_pole_radius() == pytest.approx(1.0, abs=1e-4)
    unstable = servo_loop(G, PIDGains(NAIVE.kp * 1.05 * k, NAIVE.ki * 1.05 * k, 0.0))
    assert not unstable.is_stable()
    with pytest.raises(ConfigError):
        unstable.simulate(np.ones(10))
    unstable.simulate(np.ones(10), initial="rest")  # allowed: it just diverges


def test_settling_samples():
    loop = servo_loop(G, NAIVE)
    r = loop.max_pole_radius()
    k = loop.settling_samples(1e-3)
    assert r**k <= 1e-3 < r ** (k - 1)
    assert loop.settling_samples(1e-3, cap=10) == 10


def test_mismatched_sample_time():
    with pytest.raises(ConfigError):
        ServoLoop(G, pid_tf(NAIVE, 2 * TS))

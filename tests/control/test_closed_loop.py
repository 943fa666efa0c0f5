"""Servo loop: lfilter on the closed loop equals the per-sample loop; stability, margins, start;
the closed loop formed from coefficients (no python-control) is python-control's feedback to the bit."""

import control as ct
import numpy as np
import pytest

from predictive_pointing.control.closed_loop import (
    DiscreteTF,
    ServoLoop,
    as_transfer_function,
    closed_loop_tfs,
    servo_loop,
    tf_coefficients,
)
from predictive_pointing.control.mirror import mirror_discrete, mirror_tf
from predictive_pointing.control.pid import PIDGains, pid_discrete, pid_tf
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


def _bits(sys):
    return [(np.asarray(p).dtype, np.asarray(p).shape, np.asarray(p).tobytes()) for p in (sys.num[0][0], sys.den[0][0])]


@pytest.mark.parametrize("gains", [NAIVE, BRISK, PIDGains(0.55, 0.23, 2.4e-4), PIDGains(0.0, 0.1, 0.0),
                                   PIDGains(1.3, 0.0, 3e-3), PIDGains(-0.2, 0.4, -1e-4)])
@pytest.mark.parametrize("mirror", [(200.0, 0.35, TS), (180.0, 0.315, 0.000244), (900.0, 0.05, 1e-4)])
def test_closed_loop_from_coefficients_is_python_control_feedback_to_the_bit(gains, mirror):
    Gd, Cd = mirror_discrete(*mirror), pid_discrete(gains, mirror[2])
    Gc, Cc = mirror_tf(*mirror), pid_tf(gains, mirror[2])
    t_ref, u_ref = ct.feedback(Cc * Gc, 1), ct.feedback(Cc, Gc)
    for args in ((Cd, Gd), (Cc, Gc), (Cd, Gc)):  # DiscreteTF, python-control or mixed
        t, u = closed_loop_tfs(*args, mirror[2])
        assert _bits(t) == _bits(t_ref) and _bits(u) == _bits(u_ref)
    loop = ServoLoop(Gd, Cd)
    T, U = loop.closed_loop()
    assert isinstance(T, ct.TransferFunction) and _bits(T) == _bits(t_ref) and _bits(U) == _bits(u_ref)
    ref = ServoLoop(Gc, Cc)
    for x, y in ((loop._bm, ref._bm), (loop._am, ref._am), (loop._bu, ref._bu), (loop._au, ref._au)):
        assert x.tobytes() == y.tobytes()


def test_light_and_python_control_loops_simulate_identically():
    light, full = ServoLoop(mirror_discrete(200.0, 0.35, TS), pid_discrete(BRISK, TS)), ServoLoop(G, pid_tf(BRISK, TS))
    ref = 40.0 + np.cumsum(np.random.default_rng(5).normal(size=(2, 3000)), axis=1)
    for a, b in zip(light.simulate(ref), full.simulate(ref)):
        assert a.tobytes() == b.tobytes()
    assert light.settling_samples() == full.settling_samples()
    gm = ct.stability_margins(light.open_loop)[0]  # python-control objects where they are needed
    assert light.margins()["gain_margin"] == full.margins()["gain_margin"] == gm
    assert isinstance(servo_loop(G, BRISK).pid, DiscreteTF)


def test_discrete_tf_trims_like_python_control_and_converts():
    sys = DiscreteTF([0.0, 0.0, 1.0, 2.0], [0.0, 1.0, -0.5, 0.0], TS)
    assert sys.num[0][0].tolist() == [1.0, 2.0] and sys.den[0][0].tolist() == [1.0, -0.5, 0.0]
    ref = ct.tf([0.0, 0.0, 1.0, 2.0], [0.0, 1.0, -0.5, 0.0], TS)
    assert _bits(sys) == _bits(ref) and _bits(sys.tf) == _bits(ref)
    assert as_transfer_function(sys) is sys.tf and as_transfer_function(ref) is ref
    assert DiscreteTF([0.0, 0.0], [1.0], TS).num[0][0].tolist() == [0.0]
    b, a = tf_coefficients(sys)  # (z + 2) / (z^2 - 0.5 z) -> (z^-1 + 2 z^-2) / (1 - 0.5 z^-1)
    assert b.tolist() == [0.0, 1.0, 2.0] and a.tolist() == [1.0, -0.5, 0.0]
    with pytest.raises(ValueError, match="denominator"):
        DiscreteTF([1.0], [0.0, 0.0], TS)


def test_discrete_tf_block_algebra_is_python_controls():
    Gd, Cd = mirror_discrete(200.0, 0.35, TS), pid_discrete(BRISK, TS)
    Cc = pid_tf(BRISK, TS)
    dz = ct.tf([0.5, 0.5], [1.0, 0.0], TS)
    for got, want in ((Cd * Gd, Cc * G), (Cc * Gd, Cc * G), (Gd * dz, G * dz), (2.0 * Gd, 2.0 * G),
                      (Gd - G, G - G), (1 - Gd, 1 - G), (Gd + Cd, G + Cc), (-Gd, -G)):
        assert isinstance(got, ct.TransferFunction) and _bits(got) == _bits(want)


def test_roots_outside_counts_the_roots_beyond_the_radius():
    """Known answers, and np.roots on polynomials whose roots are not within 1e-2 of the circle."""
    from predictive_pointing.control.closed_loop import roots_outside

    assert roots_outside([1.0, -0.5]) == 0 and roots_outside([1.0, -0.5], 0.4) == 1
    p = np.convolve([1.0, -1.05], [1.0, -0.3])  # roots 1.05 and 0.3 (in z)
    assert roots_outside(p) == 1 and roots_outside(p, 1.1) == 0 and roots_outside(p, 0.2) == 2
    assert roots_outside([2.0]) == 0 and roots_outside([1.0, 0.0, 0.0]) == 0  # (trailing zeros: roots at 0)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(200):
        m = int(rng.integers(2, 40))
        r, ph = rng.uniform(0.5, 1.3, m), rng.uniform(0.0, np.pi, m)
        z = np.concatenate([r[: m // 2] * np.exp(1j * ph[: m // 2]), r[: m // 2] * np.exp(-1j * ph[: m // 2]), r[-1:]])
        c = np.real(np.poly(z))
        rad = np.abs(np.roots(c))
        if np.min(np.abs(rad - 0.999)) < 1e-2:
            continue
        checked += 1
        assert roots_outside(c, 0.999) == int(np.sum(rad >= 0.999))
    assert checked > 150

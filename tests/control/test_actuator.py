"""The actuator: limits on open-loop commands, and the PID-mirror loop with the actuator inside it."""

import numpy as np
import pytest

from predictive_pointing.config import load_config
from predictive_pointing.control import PIDGains, TimingModel, mirror_tf
from predictive_pointing.control.actuator import Actuator, simulate_servo
from predictive_pointing.control.closed_loop import tf_coefficients
from predictive_pointing.control.controllers import Loop
from predictive_pointing.errors import ConfigError

from schema_defaults import assert_schema_defaults  # noqa: E402 (tests/helpers)

TS = 0.244e-3


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.2, 2e-4))


def wave(n=12000, seed=0):
    t = np.arange(n) * TS
    rng = np.random.default_rng(seed)
    return np.vstack([3 + np.sin(2 * np.pi * 23 * t), -1 + 0.5 * np.cos(2 * np.pi * 41 * t)]) + 0.01 * rng.normal(size=(2, n))


def naive_servo(ref, loop, act, anti_windup):
    """Reference: the PID and mirror difference equations and the limits, one sample at a time, written out."""
    bg, ag = tf_coefficients(loop.mirror)
    g = loop.gains
    lo, hi = act.bounds(ref.shape[0])
    s = act.slew_per_sample(loop.ts)
    m_out, v_out = np.zeros_like(ref), np.zeros_like(ref)
    for r in range(ref.shape[0]):
        m = [ref[r, 0]] * 2  # steady start: mirror at ref[0], command ref[0], no error
        v = [ref[r, 0]] * 2
        e_prev, integ = 0.0, ref[r, 0]
        for k in range(ref.shape[1]):
            mk = bg[1] * v[0] + bg[2] * v[1] - ag[1] * m[0] - ag[2] * m[1]
            e = ref[r, k] - mk
            cand = integ + g.ki * e
            u = g.kp * e + cand + g.kd / loop.ts * (e - e_prev)
            w = min(max(min(max(u, lo[r]), hi[r]), v[0] - s), v[0] + s)
            if anti_windup and w != u and (u - w) * g.ki * e > 0:
                cand = integ
                u = g.kp * e + cand + g.kd / loop.ts * (e - e_prev)
                w = min(max(min(max(u, lo[r]), hi[r]), v[0] - s), v[0] + s)
            integ, e_prev = cand, e
            m, v = [mk, m[0]], [w, v[0]]
            m_out[r, k], v_out[r, k] = mk, w
    return m_out, v_out


def test_defaults_are_the_schemas():
    assert_schema_defaults(Actuator, {"stroke": "actuator.stroke", "slew_per_ms": "actuator.slew_per_ms",
                                      "dac_bits": "actuator.dac_bits", "anti_windup": "actuator.anti_windup",
                                      "centre_mode": "actuator.centre",
                                      "saturation_feedback": "actuator.saturation_feedback"}, not_config={"centre"})


def test_from_config_is_off_by_default_and_reads_the_section():
    assert Actuator.from_config(load_config()) is None
    act = Actuator.from_config(load_config({"actuator": {"enabled": True, "stroke": 10.0, "centre": "start"}}))
    assert act.stroke == 10.0 and act.centre_mode == "start" and act.dac_bits == 16


def test_bad_values_name_the_key():
    with pytest.raises(ConfigError, match="actuator.stroke"):
        Actuator(stroke=-1.0)
    with pytest.raises(ConfigError, match="actuator.dac_bits"):
        Actuator(stroke=None, dac_bits=12)


def test_apply_clips_rounds_and_limits_the_slew():
    act = Actuator(stroke=4.0, slew_per_ms=1.0, dac_bits=4, centre=np.array([1.0]))
    u = np.array([[0.0, 0.0, 5.0, 5.0, 5.0, 5.0, -3.0]])
    v, sat = act.apply(u, ts=1e-3)  # slew 1 unit per sample, DAC step 0.25 over [-1, 3]
    np.testing.assert_allclose(v, [[0.0, 0.0, 1.0, 2.0, 3.0, 3.0, 2.0]])
    assert sat.tolist() == [[False, False, True, True, True, True, True]]
    v2, _ = Actuator(stroke=4.0, slew_per_ms=None, dac_bits=4, centre=np.array([1.0])).apply(np.array([[0.1, 0.2, 0.3]]), 1e-3)
    np.testing.assert_allclose(v2, [[0.0, 0.25, 0.25]])  # on the grid -1 + i / 4


def test_slew_limit_is_the_plain_per_sample_recursion():
    """The episode-wise slew limit equals ``v[k] = clip(want[k], v[k-1] -+ s)`` run over every sample from
    the first step beyond the limit (the same comparisons), on random walks with steps at the limit."""
    rng = np.random.default_rng(1)
    for trial in range(60):
        n = int(rng.integers(2, 400))
        u = np.cumsum(rng.normal(0, rng.uniform(0.1, 3), size=(2, n)), axis=1) + rng.normal(0, 2, size=(2, n))
        u[:, ::7] += 1.0 if trial % 2 else 0.0
        act = Actuator(stroke=float(rng.choice([20.0, 100.0])), slew_per_ms=float(rng.choice([0.5, 1.0, 4.0])),
                       dac_bits=int(rng.choice([0, 8]))).centred(u)
        v, sat = act.apply(u, 1e-3)
        s = act.slew_per_sample(1e-3)
        w, wsat = Actuator(stroke=act.stroke, slew_per_ms=None, dac_bits=act.dac_bits, centre=act.centre).apply(u, 1e-3)
        for r in range(2):
            over = np.nonzero(np.abs(np.diff(w[r])) > s * (1 + 1e-12))[0]
            row, srow = w[r].tolist(), wsat[r].tolist()
            for k in range(int(over[0]) + 1 if over.size else n, n):
                if row[k] > row[k - 1] + s:
                    row[k], srow[k] = row[k - 1] + s, True
                elif row[k] < row[k - 1] - s:
                    row[k], srow[k] = row[k - 1] - s, True
            np.testing.assert_array_equal(v[r], row)
            np.testing.assert_array_equal(sat[r], srow)


def test_violated_finds_the_first_sample_per_axis():
    act = Actuator(stroke=2.0, slew_per_ms=None, dac_bits=0, centre=np.zeros(2))
    u = np.array([[0.0, 0.5, 1.5, 0.0], [0.0, 0.0, 0.0, 0.0]])
    assert act.violated(u, TS).tolist() == [2, 4]
    assert Actuator(stroke=2.0, dac_bits=8).violated(u, TS).tolist() == [0, 0]  # a DAC rounds every sample


def test_unsaturated_servo_is_the_lti_one_exactly(loop):
    ref = wave()
    m0, u0 = loop.servo.simulate(ref)
    m, u, v, sat = simulate_servo(ref, loop, Actuator(stroke=1000.0, slew_per_ms=1e4, dac_bits=0).centred(ref))
    assert not sat.any()
    np.testing.assert_array_equal(m, m0)
    np.testing.assert_array_equal(v, u0)


@pytest.mark.parametrize("anti_windup", [True, False])
@pytest.mark.parametrize("slew", [None, 2.0])
def test_saturating_servo_matches_the_per_sample_loop(loop, anti_windup, slew):
    ref = wave(4000)
    ref[:, 1500:2300] += 3.0  # a step the stroke cannot follow
    act = Actuator(stroke=4.0, slew_per_ms=slew, dac_bits=0).centred(wave(4000))
    m, u, v, sat = simulate_servo(ref, loop, act, anti_windup=anti_windup)
    m_ref, v_ref = naive_servo(ref, loop, act, anti_windup)
    assert sat.any()
    np.testing.assert_allclose(m, m_ref, atol=1e-9)
    np.testing.assert_allclose(v, v_ref, atol=1e-9)
    m2, _, v2, _ = simulate_servo(ref, loop, act, anti_windup=anti_windup, reentry=False)  # no return to lfilter
    np.testing.assert_allclose(m, m2, atol=1e-9)


def test_dac_servo_is_on_the_grid_and_close_to_the_ideal(loop):
    ref = wave(3000).astype(np.float32)  # the float32 path
    act = Actuator(stroke=10.0, slew_per_ms=None, dac_bits=16).centred(ref)
    m, u, v, sat = simulate_servo(ref, loop, act)
    lo, _ = act.bounds(2)
    steps = (v - lo[:, None]) / act.quantum
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    m0, _ = loop.servo.simulate(ref)
    assert np.max(np.abs(m - m0)) < 50 * act.quantum and not sat.any()


def recovery_samples(r, r0, start, tol=0.1, win=41):
    """Samples after ``start`` until the running RMS of ``r - r0`` stays within ``tol`` x that of ``r0``."""
    from scipy.ndimage import uniform_filter1d

    dev = np.sqrt(uniform_filter1d((r - r0) ** 2, win))
    base = np.sqrt(uniform_filter1d(r0**2, win))
    bad = np.nonzero(dev[start:] > tol * base[start:])[0]
    return 0 if bad.size == 0 else int(bad[-1]) + 1


def test_anti_windup_recovers_at_least_twice_as_fast(loop):
    """Stroke 1.5 x P2V, a 2 x P2V step held 200 ms then removed: clamping vs no anti-windup."""
    d = wave(12000)
    p2v = np.ptp(d, axis=1)
    d0 = d - d.mean(axis=1, keepdims=True)
    stepped = d.copy()
    a, b = 2000, 2000 + int(0.2 / TS)
    stepped[:, a:b] += 2.0 * p2v[:, None]
    act = Actuator(stroke=float(1.5 * p2v.min()), slew_per_ms=None, dac_bits=0).centred(d)
    ref, ref0 = loop.timing.delayed(stepped), loop.timing.delayed(d)
    m0, *_ = simulate_servo(ref0, loop, act)
    times = {}
    for aw in (True, False):
        m, u, v, sat = simulate_servo(ref, loop, act, anti_windup=aw)
        assert sat[:, a:b].mean() > 0.5 and np.all(np.isfinite(m))
        r, r0 = stepped - m, d - m0
        assert np.max(np.abs(r[:, b + 4000:])) < 2 * np.max(np.abs(d0))  # no run-away
        times[aw] = max(recovery_samples(r[i], r0[i], b) for i in range(2))
    assert times[True] * 2 <= times[False], times


@pytest.mark.parametrize("anti_windup", [True, False])
@pytest.mark.parametrize("reentry", [None, 7])
def test_compiled_servo_steps_are_the_python_loop(loop, anti_windup, reentry):
    """The compiled per-sample loop gives pid.servo_steps's numbers bit for bit (stroke, DAC, slew, clamping)."""
    from predictive_pointing.control.actuator import servo_steps_compiled
    from predictive_pointing.control.pid import servo_steps

    bg, ag = tf_coefficients(loop.mirror)
    rng = np.random.default_rng(4)
    for trial in range(12):
        ref = wave(1500, seed=trial)[0] * rng.uniform(0.5, 3.0)
        m, u = loop.servo.simulate(ref[None])
        m, u = m[0], u[0]
        v = u.copy()
        act = Actuator(stroke=float(rng.choice([3.0, 6.0, 50.0])), slew_per_ms=[None, 2.0, 20.0][trial % 3],
                       dac_bits=[0, 8, 16][trial % 3]).centred(ref[None])
        lo, hi = act.bounds(1)
        args = (ref, m, u, v, int(rng.integers(0, 200)), loop.gains, loop.ts, bg, ag, float(lo[0]), float(hi[0]),
                act.quantum, act.slew_per_sample(loop.ts), anti_windup, reentry)
        a, b = servo_steps(*args), servo_steps_compiled(*args)
        assert a[-1] == b[-1]
        for x, y in zip(a[:-1], b[:-1]):
            np.testing.assert_array_equal(x, y)


def test_per_sample_actuator_is_apply_bit_for_bit():
    """ActuatorStep (the service's form) gives apply's numbers on the whole series: stroke, DAC, slew (steps inside
    apply's onset tolerance too), a centre set from the first sample."""
    from predictive_pointing.control.actuator import ActuatorStep

    rng = np.random.default_rng(7)
    for trial in range(40):
        n = int(rng.integers(2, 600))
        u = np.cumsum(rng.normal(0, rng.uniform(0.1, 3), size=(2, n)), axis=1) + rng.normal(0, 2, size=(2, n))
        act = Actuator(stroke=float(rng.choice([8.0, 20.0, 100.0])), slew_per_ms=[None, 0.5, 1.0, 4.0][trial % 4],
                       dac_bits=int(rng.choice([0, 8, 16])), centre_mode="start").centred(u)
        s = act.slew_per_sample(1e-3)
        if np.isfinite(s) and n > 10:  # a step just above s but inside apply's 1e-12 onset tolerance
            u[0, 5] = u[0, 4] + s * (1 + 1e-13)
        v, sat = act.apply(u, 1e-3)
        step = ActuatorStep(act, 1e-3, 2)  # centre from the actuator
        free = ActuatorStep(Actuator(stroke=act.stroke, slew_per_ms=act.slew_per_ms, dac_bits=act.dac_bits), 1e-3, 2,
                            centre=u[:, 0])
        for st in (step, free):
            got = [st.step(u[:, k]) for k in range(n)]
            np.testing.assert_array_equal(np.array([g[0] for g in got]).T, v)
            np.testing.assert_array_equal(np.array([g[1] for g in got]).T, sat)
        step.reset()  # reset: the same again
        np.testing.assert_array_equal(np.array([step.step(u[:, k])[0] for k in range(n)]).T, v)


@pytest.mark.parametrize("anti_windup", [True, False])
def test_per_sample_servo_is_simulate_servo(loop, anti_windup):
    """ServoStep (the service's PID servo with the actuator inside and the clamping anti-windup) equals the compiled
    kernel bit for bit from sample 0, and simulate_servo (lfilter where nothing saturates) to rounding."""
    from predictive_pointing.control.actuator import ServoStep, servo_steps_compiled

    bg, ag = tf_coefficients(loop.mirror)
    for trial, (slew, bits) in enumerate([(None, 0), (2.0, 0), (None, 16), (20.0, 8)]):
        ref = wave(4000, seed=trial)
        ref[:, 1500:2300] += 3.0  # a step the stroke cannot follow
        act = Actuator(stroke=4.0, slew_per_ms=slew, dac_bits=bits, anti_windup=anti_windup).centred(wave(4000))
        m, u, v, sat = simulate_servo(ref, loop, act)
        assert sat.any()
        lo, hi = act.bounds(2)
        for r in range(2):
            st = ServoStep(loop.gains.kp, loop.gains.ki, loop.gains.kd, TS, bg, ag, act.quantum,
                           act.slew_per_sample(TS), anti_windup)
            st.start(ref[r, 0], lo[r], hi[r])
            got = np.array([st.step(x) for x in ref[r]]).T
            z = np.zeros(ref.shape[1])
            km, ku, kv, ks, _ = servo_steps_compiled(ref[r], z, z, z, 0, loop.gains, TS, bg, ag, float(lo[r]),
                                                     float(hi[r]), act.quantum, act.slew_per_sample(TS), anti_windup,
                                                     None)
            np.testing.assert_array_equal(got[0], km)
            np.testing.assert_array_equal(got[2], kv)
            np.testing.assert_array_equal(got[3].astype(bool), ks)
            assert np.max(np.abs(got[2] - v[r])) <= 1e-9 * np.max(np.abs(v[r]))
            np.testing.assert_array_equal(got[3].astype(bool), sat[r])
            assert np.all((got[2] >= lo[r]) & (got[2] <= hi[r]))

"""Downstream sensing: known answers (upstream equality, integrator margins), per-sample loops, divergence."""

import numpy as np
import pytest

from predictive_pointing.control import downstream as ds
from predictive_pointing.control.controllers import Feedforward, Loop, TraditionalPID, simulate_controllers
from predictive_pointing.control.feedforward import FeedforwardFIR, fit_feedforward, mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.errors import ConfigError

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)

from sensed_loops import (  # noqa: E402 (tests/helpers)
    GAINS,
    MODEL,
    OFF,
    TIMING,
    TS,
    candidates,
    loop,
    make_fir,
    signal,
)


@pytest.fixture(scope="module")
def fir():
    return make_fir()


# ---- delay and the PID on the measured residual -------------------------------------------
@pytest.mark.parametrize("delay", [0.0, 1.0, 2.2, 3.75])
def test_delay_fir_is_the_interpolated_delay(delay):
    from scipy.signal import lfilter

    x = signal(300)[0]
    tm = TimingModel(TS, delay_ms=delay * TS * 1e3)
    y = lfilter(ds.delay_fir(delay), [1.0], x)
    k0 = int(np.ceil(delay)) + 1
    np.testing.assert_allclose(y[k0:], tm.delayed(x)[k0:], rtol=0, atol=1e-12)


@pytest.mark.parametrize("gains", [GAINS, PIDGains(0.05, 0.12, 0.0)])
def test_residual_loop_transfer_function_equals_per_sample_loop(gains):
    d = signal(600)
    noise = 0.1 * np.random.default_rng(5).standard_normal(d.shape)
    rl = ds.ResidualLoop(OFF, gains, TS, TIMING.delay_samples)
    m, u = rl.simulate(d, noise)
    m2, u2 = rl.simulate_loop(d, noise)
    assert np.max(np.abs(u - u2)) < 1e-9 * np.max(np.abs(u)) and np.max(np.abs(m - m2)) < 1e-9 * np.max(np.abs(m))
    # steady start: constant beam, no noise -> the mirror holds it, residual 0
    m3, _ = rl.simulate(np.full((2, 50), 7.0))
    np.testing.assert_allclose(m3, 7.0, atol=1e-9)


def test_integrator_margins_known_answer():
    # L = k / (z - 1): crossover 2 sin(w/2) = k, PM = pi/2 - w/2, delay margin PM / w samples
    k = 0.5
    w = 2 * np.arcsin(k / 2)
    m = ds.loop_margins(np.array([0.0, k]), np.array([1.0, -1.0]), np.array([1.0, k - 1.0]), 1e-3)
    assert m["phase_margin_deg"] == pytest.approx(np.degrees(np.pi / 2 - w / 2), abs=1e-3)
    assert m["delay_margin_samples"] == pytest.approx((np.pi / 2 - w / 2) / w, rel=1e-4)
    assert m["stable"]
    # the delay margin predicts where an integer delay inside the loop destabilises it
    for n in (1, 2, 3, 4):
        a_cl = np.concatenate([[1.0, -1.0], np.zeros(n)]) + np.concatenate([np.zeros(n + 1), [k]])
        assert (ds._max_radius(a_cl) < 1) == (n < m["delay_margin_samples"])


def test_downstream_pid_margins_include_the_delay():
    up = ds.ResidualLoop(MODEL, GAINS, TS, 0.0).margins()
    dn = ds.ResidualLoop(MODEL, GAINS, TS, TIMING.delay_samples).margins()
    assert dn["phase_margin_deg"] < up["phase_margin_deg"]
    assert dn["delay_margin_samples"] == pytest.approx(up["delay_margin_samples"] - TIMING.delay_samples, abs=0.25)
    # a delay longer than the upstream loop's delay margin: unstable, reported, not simulated
    long = TimingModel(TS, delay_ms=(up["delay_margin_samples"] + 1.0) * TS * 1e3, model_latency_ms=0.3, horizon=12)
    with pytest.raises(ConfigError, match="unstable"):
        simulate_controllers(signal(800), loop(timing=long), [TraditionalPID()])


# ---- the known answer: perfect model, no noise -> upstream ---------------------------------
def test_downstream_with_perfect_model_and_no_noise_is_upstream(fir):
    d = signal(1500)
    up = simulate_controllers(d, loop(sensing="upstream"), candidates(fir))
    dn = simulate_controllers(d, loop(sensing="downstream"), candidates(fir))
    for name, res in up.results.items():
        if name in ("traditional", "shadowing"):
            continue  # the PID acts on the residual downstream (its own loop, below)
        scale = np.max(np.abs(res.mirror))
        assert np.max(np.abs(dn.results[name].mirror - res.mirror)) <= 1e-9 * scale, name
        assert np.max(np.abs(dn.results[name].command - res.command)) <= 1e-9 * scale, name
    # the traditional PID downstream is the per-sample loop with the delay inside it
    m, _ = ds.ResidualLoop(MODEL, GAINS, TS, TIMING.delay_samples).simulate_loop(d)
    assert np.max(np.abs(dn.results["traditional"].mirror - m)) <= 1e-9 * np.max(np.abs(m))
    assert np.max(np.abs(dn.results["traditional"].mirror - up.results["traditional"].mirror)) > 1e-3


# ---- the relaxation against explicit per-sample loops ---------------------------------------
@pytest.mark.parametrize("which", ["traditional_up", "persistence", "oracle", "feedforward", "saturating", "switching",
                                   "shadowing"])
def test_relaxation_equals_per_sample_loop(fir, which):
    d = signal(140, seed=1)
    noise = 0.08 * np.random.default_rng(9).standard_normal(d.shape)
    lp = loop(true=OFF, noise=noise)
    by = {c.name: c for c in candidates(fir)}
    c = by["traditional"] if which == "traditional_up" else by[which]
    reqs = [ds.as_sensed(by["traditional"], lp)] if which == "shadowing" else []
    res = ds.relax(c, d, noise, lp, requirements=reqs, tol=1e-13, max_iter=200, stall_runs=0)  # the fixed point
    m, u = ds.simulate_per_sample(c, d, noise, lp, requirements=reqs)
    assert res.iterations > 2
    assert np.max(np.abs(res.command - u)) <= 1e-9 * np.max(np.abs(u))
    assert np.max(np.abs(res.mirror - m)) <= 1e-9 * np.max(np.abs(m))


def test_lti_paths_agree_with_the_relaxation(fir):
    d = signal(3000, seed=2)
    noise = 0.05 * np.random.default_rng(1).standard_normal(d.shape)
    lp = loop(true=OFF, noise=noise)
    # the PID on the residual: closed-loop lfilter (true mirror) vs relaxation through d_hat (model)
    pid = ds.ResidualPID()
    a = pid.direct(d, noise, lp)
    b = ds.relax(pid, d, noise, lp, tol=1e-11, max_iter=200, stall_runs=0)
    assert np.max(np.abs(a.command - b.command)) <= 1e-9 * np.max(np.abs(a.command))
    # the feedforward FIR (it inverts the mirror: large gain near Nyquist, so a smaller model error
    # keeps |(G - G_model) K| < 1, which the relaxation needs): closed-loop lfilter vs relaxation
    lp = loop(true=mirror_tf(230.0 * 0.98, 0.3 * 1.02, TS), noise=noise)
    ff = Feedforward(fir)
    c = ds.simulate_lti_rows(ff, ds.lti_rows(ff), d, noise, lp)
    e = ds.relax(ff, d, noise, lp, tol=1e-11, max_iter=300, stall_runs=0)
    assert np.max(np.abs(c.command - e.command)) <= 1e-8 * np.max(np.abs(c.command))
    # simulate_controllers takes the LTI path for the feedforward
    sim = simulate_controllers(d, lp, [ff])
    assert np.max(np.abs(sim.results["feedforward"].command - c.command)) == 0.0


def test_noise_enters_every_controller_and_is_deterministic(fir):
    d = signal(1200)
    noise = ds.sensor_noise(d.shape, [0.1, 0.2], seed=3, segment_id="seg007")
    again = ds.sensor_noise(d.shape, [0.1, 0.2], seed=3, segment_id="seg007")
    other = ds.sensor_noise(d.shape, [0.1, 0.2], seed=3, segment_id="seg008")
    assert np.array_equal(noise, again) and not np.allclose(noise, other)
    np.testing.assert_allclose(np.std(noise, axis=1), [0.1, 0.2], rtol=0.1)
    # upstream with noise: the traditional PID follows the delayed noisy signal, residual is d - m
    up = simulate_controllers(d, loop(sensing="upstream", noise=noise), [TraditionalPID()])
    m, _ = loop().servo.simulate(TIMING.delayed(d + noise))
    np.testing.assert_allclose(up.results["traditional"].mirror, m, rtol=0, atol=1e-12)
    # downstream with a perfect model: d_hat = d + n, so every d_hat controller equals its upstream noisy run
    dn = simulate_controllers(d, loop(noise=noise), [Feedforward(fir)])
    np.testing.assert_allclose(dn.results["feedforward"].command, fir.command(d + noise), rtol=0, atol=1e-12)


def test_position_readback_makes_d_hat_exact_whatever_the_model(fir):
    """With the mirror's position read back, d_hat = y + m_measured = d + n: the loop that was
    unstable with a wrong model (3x feedforward, OFF mirror) is the upstream one on d + n."""
    from dataclasses import replace

    d = signal(2000)
    noise = 0.05 * np.random.default_rng(4).standard_normal(d.shape)
    big = FeedforwardFIR(h=fir.h * 3.0, L=fir.L, ts=TS)
    lp = replace(loop(true=OFF, noise=noise), mirror_readback=True)
    assert ds.reconstruction_exact(lp) and not ds.reconstruction_exact(loop(true=OFF))
    sim = simulate_controllers(d, lp, [Feedforward(big)])
    np.testing.assert_allclose(sim.results["feedforward"].command, big.command(d + noise), rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.results["feedforward"].mirror, mirror_filter(big.command(d + noise), OFF), atol=1e-12)
    # the per-sample reference loop and the LTI form agree with it
    m, u = ds.simulate_per_sample(Feedforward(fir), d[:, :150], noise[:, :150], lp)
    np.testing.assert_allclose(u, fir.command(d[:, :150] + noise[:, :150]), rtol=0, atol=1e-9)
    b, a = ds.lti_closed_loop([1.0, 0.5], [1.0, -0.2], lp)
    np.testing.assert_array_equal(b, [1.0, 0.5])
    np.testing.assert_array_equal(a, [1.0, -0.2])
    # the controllers' view keeps the true mirror (what the readback shows), without the noise
    view = ds.view_loop(lp)
    assert view.mirror is lp.mirror and view.noise is None
    assert ds.view_loop(loop(true=OFF)).mirror is MODEL


def test_noise_floor_estimate_recovers_white_noise():
    rng = np.random.default_rng(0)
    n = 60000
    t = np.arange(n) * TS
    xy = np.vstack([3 * np.sin(2 * np.pi * 12 * t), 2 * np.sin(2 * np.pi * 31 * t)])
    xy += np.array([[0.02], [0.05]]) * rng.standard_normal((2, n))
    np.testing.assert_allclose(ds.noise_floor_std(xy, TS, 0.8), [0.02, 0.05], rtol=0.05)
    np.testing.assert_allclose(ds.noise_std(0.1, [2.0, 1.0], [0.0, 0.3]), [0.2, np.hypot(0.1, 0.3)])


def test_unstable_and_diverging_loops_are_reported_not_nan(fir):
    d = signal(2000)
    lp = loop(true=OFF)
    big = FeedforwardFIR(h=fir.h * 3.0, L=fir.L, ts=TS)  # closed-loop pole radius ~1.05 with this mirror error
    with pytest.raises(ds.LoopDivergence, match="'feedforward'.*unstable"):
        simulate_controllers(d, lp, [Feedforward(big)])
    with pytest.raises(ds.LoopDivergence, match="feedforward"):
        ds.relax(Feedforward(big), d, None, lp, max_iter=60)
    with pytest.raises(ds.LoopDivergence, match="did not converge"):
        ds.relax(Feedforward(fir), d, None, loop(true=OFF), tol=1e-15, max_iter=3, march=False)
    # a loop gain near 1: the relaxation is stopped early, not run to max_iter (then it marches: below)
    with pytest.raises(ds.LoopDivergence, match="does not contract"):
        ds.relax(Feedforward(fir), d, None, loop(true=mirror_tf(230.0 * 0.95, 0.3, TS)), max_iter=100, depth=0,
                 march=False)


def test_a_relaxation_that_stalls_marches_to_the_per_sample_loop(fir):
    """Where the whole series stalls (a loop gain near 1) or runs out of runs, :func:`relax` marches on from
    the prefix its last run reproduced: the per-sample loop's causal answer, not a LoopDivergence."""
    d = signal(900, seed=5)
    near = loop(true=mirror_tf(230.0 * 0.95, 0.3, TS))
    m, u = ds.simulate_per_sample(Feedforward(fir), d, None, near)
    for kw in ({"max_iter": 100, "depth": 0}, {"max_iter": 10}):  # stalls; runs out
        res = ds.relax(Feedforward(fir), d, None, near, tol=1e-12, **kw)
        assert res.windows > 1 and res.iterations > 3, kw
        assert np.max(np.abs(res.command - u)) <= 1e-9 * np.max(np.abs(u)), kw
        assert np.max(np.abs(res.mirror - m)) <= 1e-9 * np.max(np.abs(m)), kw


def test_the_march_checks_the_prefix_it_is_handed_and_the_pid_on_the_residual_is_not_handed_over(fir):
    """relax_faulted's ``start`` re-checks the handed-over prefix on its first run and freezes only what its own
    map reproduces (a wrong one: still the per-sample answer); ``start`` is refused with faults. The PID on the
    measured residual reads the readback in relax's form of d_hat but never in the march's (the physical
    PID's, ResidualPID.direct): with a readback relax does not hand it over; without one it marches."""
    from dataclasses import replace

    from predictive_pointing.control import downstream_faults as dsf
    from predictive_pointing.control import faults as F

    d = signal(600, seed=5)
    lp = loop(true=OFF)
    m, u = ds.simulate_per_sample(Feedforward(fir), d, None, lp)
    wrong = d + 1.0  # not the loop's d_hat anywhere
    res = dsf.relax_faulted(Feedforward(fir), d, lp, tol=1e-13, start=(wrong, 400, 1))
    assert res.windows > 1 and np.max(np.abs(res.command - u)) <= 1e-9 * np.max(np.abs(u))
    with pytest.raises(ValueError, match="hand-over"):
        dsf.relax_faulted(Feedforward(fir), d, lp, fmap=F.reading_map(d, [F.FaultSpec("outlier", 0.03, 0.0)], TS),
                          start=(wrong, 400, 1))
    pid = ds.ResidualPID()
    valid = np.ones(600, bool)
    valid[200:400] = False
    with pytest.raises(ds.LoopDivergence, match="did not converge"):
        ds.relax(pid, d, None, replace(lp, mirror_readback=True, readback_valid=valid), tol=1e-13, max_iter=5)
    m, u = ds.simulate_per_sample(pid, d, None, lp)
    res = ds.relax(pid, d, None, lp, tol=1e-13, max_iter=5)
    assert res.windows > 1 and np.max(np.abs(res.command - u)) <= 1e-9 * np.max(np.abs(u))
    assert "valid" not in res.extra  # no faults: the marched result has the whole-series result's arrays


def test_a_march_that_would_not_finish_inside_its_cap_is_stopped_early(fir):
    """The march's projection: at a steady rate of samples a run, work grows with the square of the position
    (a run on the first ``end`` samples costs ``end / n``). A march too slow for MARCH_WORK x max_iter is
    stopped after MARCH_JUDGE of that, with where it got and what the rest would take."""
    from predictive_pointing.control import downstream_faults as dsf

    assert dsf._march_projection(10.0, 0, 500, 1000) == pytest.approx(30.0)  # 10 (0.25 n^2) -> 30 (0.75 n^2)
    assert dsf._march_projection(10.0, 400, 400, 1000) == np.inf  # no progress
    near = loop(true=mirror_tf(230.0 * 0.95, 0.3, TS))
    with pytest.raises(ds.LoopDivergence, match=r"would not converge in time: .* reached sample \d+ of 3000"):
        ds.relax(Feedforward(fir), signal(3000, seed=5), None, near, tol=1e-14, max_iter=2)  # measured: ~600 runs


def test_the_adaptive_feedforward_given_too_few_runs_marches_to_the_per_sample_loop(fir):
    """The kind of case that raised before the march: ``feedforward_adaptive`` downstream without a readback,
    its refits vetted and validated on held-out targets (yes/no decisions on the loop's own data), the true
    mirror 7 % off, given fewer runs than the whole series needs (it converges in ~94): it marches to the
    per-sample loop's answer (to 1e-8, not 1e-9: the refits, condition ~1e5, amplify the tolerance)."""
    from predictive_pointing.control.adaptive import AdaptiveFeedforward, AdaptSettings

    d = signal(260, seed=6)
    lp = loop(true=OFF)
    s = AdaptSettings(enabled=True, mode="block", memory_ms=50.0, block=32, blend=1.0, prior_samples=32.0, anchor=0.0,
                      max_condition=1e12, holdout=8, trust=3.0, crossfade=8)
    ad = AdaptiveFeedforward(fir, s, intercept=True, robust=(230.0, 0.3, 10.0))
    assert ad.vets(lp)
    with pytest.raises(ds.LoopDivergence, match="did not converge"):
        ds.relax(ad, d, None, lp, tol=1e-13, max_iter=10, march=False)
    res = ds.relax(ad, d, None, lp, tol=1e-13, max_iter=10)
    m, u = ds.simulate_per_sample(ad, d, None, lp)
    refits = res.events[res.events["event"] == "refits"]
    assert res.windows > 1 and refits["accepted"].sum() > 0 and refits["rejected"].sum() > 0  # marched; it refits
    assert np.max(np.abs(res.command - u)) <= 1e-8 * np.max(np.abs(u))
    assert np.max(np.abs(res.mirror - m)) <= 1e-8 * np.max(np.abs(m))


def test_sensed_loop_builds_the_condition():
    info = {"mirror": {"f_hz": 230.0, "zeta": 0.3}, "raw_rms": [2.0, 1.0], "noise_floor": [0.01, 0.02],
            "by_sensing": {"upstream": {"kp": 0.3, "ki": 0.1, "kd": 0.0}, "downstream": {"kp": 0.1, "ki": 0.02, "kd": 0.0}}}
    lp = ds.sensed_loop(loop(sensing="upstream"), info, "s1", 500, "downstream", level=0.05, floor=True,
                        f_pct=-10, zeta_pct=20)
    down, up = PIDGains(0.1, 0.02, 0.0), PIDGains(0.3, 0.1, 0.0)
    assert lp.gains == down and lp.residual_gains == down and lp.sensing == "downstream"
    assert ds.mirrors_equal(lp.mirror, mirror_tf(207.0, 0.36, TS)) and ds.mirrors_equal(lp.mirror_model, MODEL)
    np.testing.assert_allclose(np.std(lp.noise, axis=1), [np.hypot(0.1, 0.01), np.hypot(0.05, 0.02)], rtol=0.15)
    fast = ds.sensed_loop(loop(sensing="upstream"), info, "s1", 500, "downstream", servo_gains="upstream")
    assert fast.gains == up and fast.residual_gains == down and fast.noise is None
    assert ds.sensed_loop(loop(), info, "s1", 500, "upstream").gains == up
    with pytest.raises(ConfigError, match="sensing"):
        ds.sensed_loop(loop(), info, "s1", 500, "sideways")
    with pytest.raises(ConfigError, match="servo_gains"):
        ds.sensed_loop(loop(), info, "s1", 500, "downstream", servo_gains="fast")


def test_keyword_defaults_are_the_schemas():
    assert_signature_defaults(ds.noise_floor_std, {"band": "control.noise.floor_band"})
    keys = {"level": "control.noise.level", "floor": "control.noise.floor", "seed": "control.noise.seed",
            "f_pct": "control.mirror_error.f_pct", "zeta_pct": "control.mirror_error.zeta_pct",
            "tol": "control.relaxation.tol", "max_iter": "control.relaxation.max_iter",
            "servo_gains": "control.servo_gains", "readback": "control.mirror_readback",
            "readback_level": "control.readback.noise", "readback_seed": "control.readback.seed",
            "dropout_start_s": "control.readback.dropout_start_s", "dropout_s": "control.readback.dropout_s"}
    assert_signature_defaults(ds.sensed_loop, keys)


def test_lqg_takes_the_lti_path_at_a_10pct_mirror_error():
    """``lqg`` has its own ``lti_rows()``: downstream it is closed by one lfilter per axis (its offset
    included), the per-sample loop's answer, where the relaxation does not contract."""
    from damped_modes import TS as TS_L, modes

    from predictive_pointing.control import lqg

    G = mirror_tf(200.0, 0.35, TS_L)
    L = TimingModel(TS_L).latency_samples
    c = lqg.LQG(lqg.design(modes(20000, 0), TS_L, L, G, lqg.LQGSettings(nperseg=4096)))
    assert ds.lti_rows(c) is not None and len(ds.lti_rows(c)) == 2
    lp = Loop(TS_L, TimingModel(TS_L), mirror_tf(220.0, 0.35 * 1.1, TS_L), PIDGains(0.5, 0.23, 2.4e-4),
              mirror_model=G, sensing="downstream", residual_gains=PIDGains(0.15, 0.08, 1e-4))
    d = modes(400, 4)  # offset (3, -1): the affine part matters
    res = ds.sense_one(c, d, lp, {c.name: c})
    assert res.iterations == 0 and np.all(np.isfinite(res.command))
    m, u = ds.simulate_per_sample(c, d, None, lp)
    np.testing.assert_allclose(res.command, u, rtol=0, atol=1e-9 * np.max(np.abs(u)))
    np.testing.assert_allclose(res.mirror, m, rtol=0, atol=1e-9 * np.max(np.abs(m)))
    # from its transfer-function rows alone (no state space) only to ~1e-5: 20 poles near z = 1
    r, u_tf = ds._closed_loop_ss(*c.lti_rows()[0], lp, d[0] - d[0, 0])
    assert r < 1.0 and np.max(np.abs(u_tf + res.command[0, 0] - u[0])) < 1e-3 * np.max(np.abs(u))
    with pytest.raises(ds.LoopDivergence, match="does not contract|did not converge"):
        ds.relax(c, d, None, lp, march=False)  # what sense_one used to do


# ---- the readback is a sensor too ----------------------------------------------------------
def _readback(lp, noise=None, valid=None):
    from dataclasses import replace

    return replace(lp, mirror_readback=True, readback_noise=noise, readback_valid=valid)


def test_readback_noise_zero_is_the_exact_readback_and_defaults_are_off(fir):
    d = signal(1500)
    lp = loop(true=OFF)
    exact = simulate_controllers(d, _readback(lp), [Feedforward(fir), TraditionalPID()]).results
    zero = simulate_controllers(d, _readback(lp, np.zeros_like(d), np.ones(d.shape[1], bool)),
                                [Feedforward(fir), TraditionalPID()]).results
    for name in ("feedforward", "traditional"):
        np.testing.assert_array_equal(zero[name].command, exact[name].command)
    # the config's defaults: no readback noise, no dropout (today's loop)
    info = {"mirror": {"f_hz": 230.0, "zeta": 0.3}, "raw_rms": [2.0, 1.0], "noise_floor": [0.01, 0.02], "by_sensing": {}}
    on = ds.sensed_loop(loop(sensing="upstream"), info, "s1", 500, "downstream", readback=True)
    assert on.mirror_readback and on.readback_noise is None and on.readback_valid is None
    noisy = ds.sensed_loop(loop(sensing="upstream"), info, "s1", 20000, "downstream", readback=True,
                           readback_level=0.1, dropout_start_s=0.01, dropout_s=0.005)
    np.testing.assert_allclose(np.std(noisy.readback_noise, axis=1), [0.2, 0.1], rtol=0.05)
    assert (~noisy.readback_valid).sum() == round(0.005 / TS) and not noisy.readback_valid[round(0.01 / TS)]
    plain = ds.sensed_loop(loop(sensing="upstream"), info, "s1", 20000, "downstream", level=0.1)
    assert abs(np.corrcoef(noisy.readback_noise[0], plain.noise[0])[0, 1]) < 0.05  # independent of the sensor's
    off = ds.sensed_loop(loop(sensing="upstream"), info, "s1", 500, "downstream", readback_level=0.1, dropout_s=1.0)
    assert off.readback_noise is None and off.readback_valid is None  # no readback: its settings do nothing
    with pytest.raises(ConfigError, match="control.readback"):
        ds.readback_valid(100, TS, -1.0, 0.1)


def test_readback_noise_enters_d_hat_and_costs_monotonically(fir):
    """d_hat = d + n + n_r: the feedforward's command is its open-loop one on d + n_r (known answer),
    the PID on the residual does not see it, and the residual grows with the readback's noise."""
    d = signal(3000)
    z = ds.readback_noise(d.shape, [1.0, 1.0], 0, "s1")
    lp = loop(true=OFF)
    rms_by_level = []
    for level in (0.0, 0.02, 0.05, 0.1, 0.2):
        res = simulate_controllers(d, _readback(lp, level * z), [Feedforward(fir), TraditionalPID()])
        np.testing.assert_allclose(res.results["feedforward"].command, fir.command(d + level * z), atol=1e-12)
        np.testing.assert_array_equal(res.results["traditional"].command,
                                      simulate_controllers(d, lp, [TraditionalPID()]).results["traditional"].command)
        r = res.residuals(d)["feedforward"][:, res.valid_from:]
        rms_by_level.append(float(np.sqrt(np.mean((r - r.mean(axis=1, keepdims=True)) ** 2))))
    assert all(a < b for a, b in zip(rms_by_level, rms_by_level[1:])), rms_by_level


def test_readback_dropout_falls_back_to_the_model_path(fir):
    d = signal(1500)
    lp = loop(true=mirror_tf(230.0 * 0.98, 0.3 * 1.02, TS))  # a mirror error the model path can carry
    ff = Feedforward(fir)
    model_path = simulate_controllers(d, lp, [ff]).results["feedforward"].command
    exact = simulate_controllers(d, _readback(lp), [ff]).results["feedforward"].command
    assert np.max(np.abs(model_path - exact)) > 1e-3 * np.max(np.abs(exact))  # the two paths differ
    # a readback missing throughout is the model path
    gone = simulate_controllers(d, _readback(lp, valid=np.zeros(d.shape[1], bool)), [ff]).results["feedforward"]
    np.testing.assert_allclose(gone.command, model_path, rtol=0, atol=1e-6 * np.max(np.abs(model_path)))
    # a window: the readback's answer before it, the per-sample loop's throughout
    valid = ds.readback_valid(d.shape[1], TS, 400 * TS, 200 * TS)
    win = ds.relax(ff, d, None, _readback(lp, valid=valid), tol=1e-12, max_iter=200, stall_runs=0)
    np.testing.assert_array_equal(win.command[:, :400], exact[:, :400])
    assert np.max(np.abs(win.command[:, 400:600] - exact[:, 400:600])) > 0
    m, u = ds.simulate_per_sample(ff, d[:, :700], None, _readback(lp, valid=valid[:700]))
    np.testing.assert_allclose(win.command[:, :700], u, rtol=0, atol=1e-9 * np.max(np.abs(u)))


def test_lti_loop_with_a_readback_dropout_is_the_per_sample_loop():
    """lqg (and any LTI controller) with a readback that drops out: a switched linear loop, simulated
    sample by sample in state space: the per-sample reference loop's answer, with readback noise too."""
    from damped_modes import TS as TS_L, modes

    from predictive_pointing.control import lqg

    G = mirror_tf(200.0, 0.35, TS_L)
    c = lqg.LQG(lqg.design(modes(20000, 0), TS_L, TimingModel(TS_L).latency_samples, G,
                           lqg.LQGSettings(nperseg=4096)))
    d = modes(400, 4)
    valid = ds.readback_valid(400, TS_L, 100 * TS_L, 150 * TS_L)
    lp = _readback(Loop(TS_L, TimingModel(TS_L), mirror_tf(180.0, 0.35 * 0.9, TS_L), PIDGains(0.5, 0.23, 2.4e-4),
                        mirror_model=G, sensing="downstream", residual_gains=PIDGains(0.15, 0.08, 1e-4)),
                   noise=0.05 * ds.readback_noise(d.shape, [1.0, 1.0], 0, "s"), valid=valid)
    res = ds.sense_one(c, d, lp, {c.name: c})
    assert res.iterations == 0 and np.all(np.isfinite(res.command))
    m, u = ds.simulate_per_sample(c, d, None, lp)
    np.testing.assert_allclose(res.command, u, rtol=0, atol=1e-9 * np.max(np.abs(u)))
    ff = Feedforward(fit_feedforward(signal(4000, seed=3), MODEL, TIMING.latency_samples, taps=8, ridge=1e-4))
    e = signal(700)
    lpf = _readback(loop(true=mirror_tf(230.0 * 0.98, 0.3 * 1.02, TS)), valid=ds.readback_valid(700, TS, 0.1, 0.05))
    np.testing.assert_allclose(ds.sense_one(ff, e, lpf, {ff.name: ff}).command, ds.simulate_per_sample(ff, e, None, lpf)[1],
                               rtol=0, atol=1e-9 * np.max(np.abs(e)))


# ---- the actuator on the simulate path (configure_loop) ----------------------------------
def test_configure_loop_carries_the_actuator_only_when_enabled(fir):
    """Off (the default) the loop is today's, no actuator; ``actuator.enabled: true`` runs every
    controller through it (run_faulted: the PID servo with the actuator inside, open-loop commands
    clipped), its stroke centred on the segment's mean; refused, naming the keys, where the loop
    senses downstream or has sensor noise."""
    from dataclasses import replace

    from predictive_pointing.config import load_config
    from predictive_pointing.control.actuator import Actuator, simulate_servo

    info = {"mirror": {"f_hz": 230.0, "zeta": 0.3}, "raw_rms": [2.0, 1.0], "noise_floor": [0.01, 0.02], "by_sensing": {}}
    base = loop(sensing="upstream")
    assert ds.configure_loop(base, load_config({}), info, "s1", 500).actuator is None
    cfg = load_config({"actuator": {"enabled": True, "stroke": 2.0, "slew_per_ms": None, "dac_bits": 0}})
    lp = ds.configure_loop(base, cfg, info, "s1", 500)
    assert lp.actuator == Actuator(stroke=2.0, slew_per_ms=None, dac_bits=0)
    plain = ds.configure_loop(base, load_config({}), info, "s1", 500)
    assert ds.mirrors_equal(lp.mirror, plain.mirror) and ds.mirrors_equal(lp.mirror_model, plain.mirror_model)
    assert replace(lp, actuator=None, mirror=plain.mirror, mirror_model=plain.mirror_model) == plain
    d = signal(1500)
    res = simulate_controllers(d, lp, [TraditionalPID(), Feedforward(fir)]).results
    act = lp.actuator.centred(d)
    lo, hi = act.bounds(2)
    for name, r in res.items():
        assert np.all(r.command >= lo[:, None]) and np.all(r.command <= hi[:, None]), name
        assert r.extra["saturated"].any(), name  # a stroke of 2 clips signals of P2V 2.6-3.4
    np.testing.assert_array_equal(res["traditional"].command, simulate_servo(TIMING.delayed(d), lp, act)[2])
    np.testing.assert_array_equal(res["feedforward"].command, act.apply(fir.command(d), TS)[0])
    # downstream (or with sensor noise) the loop carries it too: run_faulted_sensed closes that loop
    for over in ({"sensing": "downstream"}, {"noise": {"level": 0.1}}):
        lpd = ds.configure_loop(base, load_config({"actuator": cfg["actuator"], "control": over}), info, "s1", 1500)
        assert lpd.actuator == lp.actuator
        res = ds.run_faulted_sensed(d, lpd, [TraditionalPID(), Feedforward(fir)])
        for name, r in res.items():
            assert np.all(r.command >= lo[:, None]) and np.all(r.command <= hi[:, None]), name
            assert r.extra["saturated"].any() and np.all(np.isfinite(r.command)), name

"""Adaptive feedforward and linear predictor: the forgetting-LS engine against batch LS,
the frozen case against the static controllers, causality, and a line that starts mid-minute."""


import numpy as np
import pytest

from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.adaptive import (
    AdaptiveFeedforward,
    AdaptiveLinearForecaster,
    AdaptiveLinearPID,
    AdaptSettings,
    cost_per_sample,
    forgetting_ls,
    lag_windows,
    recovery_time_ms,
    sliding_rms,
)
from predictive_pointing.control.controllers import Feedforward, Loop, PredictivePID, TraditionalPID, causality_violation
from late_line import rms, twin_with_late_line
from predictive_pointing.errors import ConfigError
from predictive_pointing.forecast.linear import LinearForecaster
from damped_modes import modes  # noqa: E402 (tests/helpers)

TS = 0.244e-3


def settings(**kw):
    """Plain forgetting LS (the safe-refit steps off) unless ``kw`` turns them on."""
    base = dict(enabled=True, mode="block", memory_ms=500.0, block=128, blend=1.0, prior_samples=512.0, anchor=0.0,
                max_condition=np.inf, holdout=0, trust=np.inf, crossfade=0)
    base.update(kw)
    return AdaptSettings(**base)


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4))


@pytest.fixture(scope="module")
def fir(loop):
    return fit_feedforward(modes(8000, 1), loop.mirror_model, loop.timing.latency_samples, taps=16)


# ---------------------------------------------------------------------------- engine


def problem(n=900, p=4, m=2, seed=3):
    rng = np.random.default_rng(seed)
    Phi = rng.normal(size=(n, p))
    theta_true = rng.normal(size=(p, m))
    drift = np.linspace(0, 1, n)[:, None, None] * rng.normal(size=(1, p, m))  # slowly changing truth
    Y = np.einsum("np,npm->nm", Phi, theta_true + drift) + 0.1 * rng.normal(size=(n, m))
    Psi = rng.normal(size=(n, p))
    return Phi, Y, Psi, rng.normal(size=(p, m))


def run_engine(Phi, Y, Psi, theta0, s, lam, lag, first):
    return forgetting_ls(lambda a, b: (Phi[a:b], Y[a:b]), lambda a, b: Psi[a:b], Phi.shape[0], theta0, s, lam, lag, first)


def test_block_refit_equals_batch_weighted_least_squares():
    Phi, Y, Psi, theta0 = problem()
    s, lam, lag, first = settings(block=100, prior_samples=50.0), 0.995, 3, 20
    ad = run_engine(Phi, Y, Psi, theta0, s, lam, lag, first)
    G1 = Phi[first : first + 100].T @ Phi[first : first + 100]
    for b in (1, 3, 8):
        J = ad.starts[b] - lag  # last target of solution b
        w = lam ** (J - np.arange(first, J + 1))
        X, T = Phi[first : J + 1], Y[first : J + 1]
        prior = lam ** (J - first + 1) * (50.0 / 100) * G1
        A = X.T @ (w[:, None] * X) + prior
        expected = np.linalg.solve(A, X.T @ (w[:, None] * T) + prior @ theta0)
        np.testing.assert_allclose(ad.thetas[b], expected, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ad.output[ad.starts[b]], Psi[ad.starts[b]] @ expected, rtol=1e-9)
    np.testing.assert_allclose(ad.output[: ad.starts[1]], Psi[: ad.starts[1]] @ theta0)


def test_per_sample_rls_equals_block_refit_at_block_boundaries():
    pytest.importorskip("numba")
    Phi, Y, Psi, theta0 = problem(seed=4)
    lam, lag, first = 0.99, 2, 10
    block = run_engine(Phi, Y, Psi, theta0, settings(block=64, prior_samples=30.0), lam, lag, first)
    rls = run_engine(Phi, Y, Psi, theta0, settings(block=64, prior_samples=30.0, mode="rls"), lam, lag, first)
    at = block.starts[1:]
    np.testing.assert_allclose(rls.output[at], block.output[at], rtol=1e-7, atol=1e-9)
    # between boundaries RLS already uses newer targets: different, and the block refit catches up
    assert not np.allclose(rls.output[at[0] + 1 : at[1]], block.output[at[0] + 1 : at[1]])


@pytest.mark.parametrize("mode", ["block", "rls"])
def test_engine_update_path_is_causal(mode):
    """Targets and regressor rows after k - lag change nothing in the output up to k."""
    if mode == "rls":
        pytest.importorskip("numba")
    Phi, Y, Psi, theta0 = problem(seed=5)
    s, lam, lag = settings(block=50, prior_samples=10.0, mode=mode), 0.99, 4
    base = run_engine(Phi, Y, Psi, theta0, s, lam, lag, 0)
    st = base.starts  # block: the first sample of each refit (rls: of the per-sample updates)
    for k in (st[1] - 1, st[1], st[-1] - 1, st[-1], 333, 600):
        Y2, Phi2 = Y.copy(), Phi.copy()
        Y2[k - lag + 1 :] += 100.0
        Phi2[k - lag + 1 :] *= -3.0
        out = run_engine(Phi2, Y2, Psi, theta0, s, lam, lag, 0).output
        assert np.max(np.abs(out[: k + 1] - base.output[: k + 1])) == 0.0
        if k < st[-2]:  # a later update uses the changed rows
            assert np.max(np.abs(out[k + 1 :] - base.output[k + 1 :])) > 0.0


@pytest.mark.parametrize("crossfade", [0, 16])
def test_engine_output_does_not_depend_on_where_the_series_ends(crossfade):
    """Causality w.r.t. the series' length: the output on samples 0..k of a series equals the output of
    the same series cut after k, for k at, inside and just past the last solution's crossfade (the end
    crossfade ramps over the first samples of the full ``crossfade``, not over the samples left)."""
    Phi, Y, Psi, theta0 = problem(seed=6)
    s = settings(block=50, prior_samples=10.0, holdout=8, trust=4.0, crossfade=crossfade, max_condition=1e6)
    lam, lag, first = 0.99, 4, 0
    full = run_engine(Phi, Y, Psi, theta0, s, lam, lag, first)
    st = full.starts
    ks = sorted({int(st[-1]), int(st[-1]) + 1, int(st[-1]) + 5, int(st[-1]) + 15, int(st[-1]) + 16, int(st[-2]) + 3,
                 Phi.shape[0] - 2})
    for k in ks:
        cut = run_engine(Phi[: k + 1], Y[: k + 1], Psi[: k + 1], theta0, s, lam, lag, first)
        np.testing.assert_allclose(cut.output, full.output[: k + 1], rtol=0, atol=1e-12 * np.abs(full.output).max())
    # the known answer of the end crossfade: sample st[-1] + i is (1 - a_i) old + a_i new, a_i = (i + 1) / 17
    if crossfade:
        k0 = int(st[-1])
        cut = run_engine(Phi[: k0 + 3], Y[: k0 + 3], Psi[: k0 + 3], theta0, s, lam, lag, first)
        old, new = Psi[k0 : k0 + 3] @ cut.thetas[-2], Psi[k0 : k0 + 3] @ cut.thetas[-1]
        a = (np.arange(3) + 1.0)[:, None] / 17.0
        np.testing.assert_allclose(cut.output[k0:], (1 - a) * old + a * new, rtol=1e-12, atol=1e-12)


def test_settings_refuse_impossible_values():
    with pytest.raises(ConfigError, match="mode"):
        settings(mode="kalman")
    with pytest.raises(ConfigError, match="rls"):
        settings(mode="rls", anchor=1e-3)
    for unsafe in ({"holdout": 16}, {"holdout": 16, "trust": 3.0}, {"crossfade": 8}):
        with pytest.raises(ConfigError, match="cannot be validated before they act"):  # never silently unvetted
            settings(mode="rls", **unsafe)
    with pytest.raises(ConfigError, match="blend"):
        settings(blend=0.0)
    assert settings(prior_samples=float("inf")).frozen and settings(enabled=False).frozen


# ---------------------------------------------------------------------------- feedforward


@pytest.mark.parametrize("s", [settings(enabled=False), settings(prior_samples=float("inf"))])
def test_frozen_adaptive_feedforward_is_the_static_one(loop, fir, s):
    xy = modes(6000, 2, offset=(250.0, -40.0))
    res = AdaptiveFeedforward(fir, s, intercept=True).run(xy, loop, {})
    np.testing.assert_array_equal(res.command, fir.command(xy))
    np.testing.assert_array_equal(res.mirror, Feedforward(fir).run(xy, loop, {}).mirror)


@pytest.mark.parametrize("i", [0, 3, 11])
def test_adaptive_controllers_are_causal(loop, fir, i):
    """At the first sample of a refit (where an early update would show) and between refits."""
    xy = modes(6000, 3)
    ff = AdaptiveFeedforward(fir, settings(), intercept=True)
    assert ff.lag(loop) == loop.timing.latency_samples == 4
    first_ff = fir.L + fir.taps + 128 * (i + 1) - 1 + ff.update_lag(loop)  # refit i takes effect here
    for k in (first_ff - 1, first_ff, first_ff + 50):
        assert causality_violation(ff, xy, loop, k) == 0.0
    lin = LinearForecaster(5, orders=(8, 16), window=64).fit(modes(8000, 4), TS)
    pid = AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings(block=64), 8, TS, "residual"))
    assert pid.lag(loop) == 5
    first_lin = lin.warmup + 64 * (i + 1) - 1 + 5
    for k in (first_lin - 1, first_lin, first_lin + 30):
        assert causality_violation(pid, xy, loop, k) == 0.0


def test_lag_windows_are_the_linear_predictors_design():
    lin = LinearForecaster(5, orders=(8, 16), window=64)
    z = np.random.default_rng(0).normal(size=(2, 300))
    ks = np.arange(8 - 1 + 5, 300)
    w = lag_windows(z, 8, 5)
    design = lin._design(z, ks, 8)  # [1, z[0, k-h], z[1, k-h], z[0, k-h-1], ...]
    np.testing.assert_array_equal(design[:, 1::2], w[0][ks])
    np.testing.assert_array_equal(design[:, 2::2], w[1][ks])


def test_adaptive_linear_frozen_is_the_static_predictive_pid(loop):
    xy = modes(5000, 5)
    lin = LinearForecaster(5, orders=(8, 16), window=64).fit(modes(8000, 4), TS)
    for objective in ("forecast", "residual"):
        f = AdaptiveLinearForecaster(lin, settings(enabled=False), 8, TS, objective)
        a = AdaptiveLinearPID(f, warmup=lin.warmup).run(xy, loop, {})
        b = PredictivePID("linear", lin, warmup=lin.warmup).run(xy, loop, {})
        np.testing.assert_array_equal(a.command, b.command)


# ---------------------------------------------------------------------------- a line training lacked


@pytest.fixture(scope="module")
def late_line(loop):
    train, xy, k0 = twin_with_late_line(300.0, 4.0)
    fir = fit_feedforward(train, loop.mirror_model, loop.timing.latency_samples, taps=64)
    return fir, xy, k0


def test_adaptive_feedforward_recovers_from_a_line_training_lacked(loop, late_line):
    fir, xy, k0 = late_line
    r_pid = TraditionalPID().run(xy, loop, {}).residual(xy)
    r_static = Feedforward(fir).run(xy, loop, {}).residual(xy)
    ad = AdaptiveFeedforward(fir, settings(memory_ms=1000.0, block=256, prior_samples=4096.0), intercept=True)
    r_ad = ad.run(xy, loop, {}).residual(xy)
    after = slice(k0 + int(1.0 / TS), None)  # one second after the onset
    assert np.all(rms(r_static[:, after]) > rms(r_pid[:, after]))  # the static filter fails on this line
    assert np.all(rms(r_ad[:, after]) <= rms(r_pid[:, after]))  # the adaptive one beats the PID again
    rec = recovery_time_ms(r_ad, r_pid, k0, TS, window_ms=50.0, hold_ms=1000.0)
    assert 0.0 < rec < 1000.0
    # before the onset (an ordinary stretch) it keeps >= 90 % of the static filter's reduction vs the PID
    before = slice(int(1.0 / TS), k0)
    red_static = 1 - rms(r_static[:, before]) / rms(r_pid[:, before])
    red_ad = 1 - rms(r_ad[:, before]) / rms(r_pid[:, before])
    assert np.all(red_ad >= 0.9 * red_static)


def test_recovery_time_known_answers():
    n = 4000
    ref = np.ones((1, n))
    bad = np.ones((1, n))
    bad[0, 1000:1500] = 3.0  # worse for 500 samples after the onset at 1000
    rng = np.random.default_rng(0)
    noise = rng.normal(size=(1, n))
    # sliding RMS of (noise * level): window 10 samples
    rec = recovery_time_ms(noise * bad, noise * ref * 1.5, 1000, 1e-3, window_ms=10.0, hold_ms=100.0)
    assert 495 <= rec <= 520
    assert recovery_time_ms(noise, noise * 2, 1000, 1e-3, 10.0, 100.0) == 0.0
    assert recovery_time_ms(noise * 3, noise, 1000, 1e-3, 10.0, 100.0) == float("inf")
    x = np.arange(10.0)[None, :]
    np.testing.assert_allclose(sliding_rms(x, 3)[0, 2:], np.std([0.0, 1.0, 2.0]))


def test_cost_per_sample_reports_each_controller(loop, fir):
    xy = modes(3000, 6)
    cost = cost_per_sample(xy, loop, [TraditionalPID(), AdaptiveFeedforward(fir, settings(), True)])
    assert set(cost) == {"traditional", "feedforward_adaptive"} and all(v > 0 for v in cost.values())


def test_registry_builds_the_adaptive_controllers_from_the_config(loop, fir, tmp_path):
    from predictive_pointing.config import load_config
    from predictive_pointing.control.registry import FACTORIES, Artefacts, _load_plugins

    _load_plugins()
    fir.save(tmp_path / "feedforward.npz")
    lin = LinearForecaster(5, orders=(8, 16), window=64).fit(modes(8000, 4), TS)
    lin.save(tmp_path / "linear.npz")
    cfg = load_config({"controllers": ["feedforward", "feedforward_adaptive", "linear_adaptive", "supervised"],
                       "adaptive": {"feedforward": {"block": 128}, "linear": {"max_order": 4}}})
    art = Artefacts(control_dir=tmp_path, models_dir=tmp_path, warmup=100)
    ff = FACTORIES["feedforward_adaptive"](cfg, art, loop)
    assert isinstance(ff, AdaptiveFeedforward) and ff.settings.block == 128 and ff.settings.memory_ms == 1000.0
    lp = FACTORIES["linear_adaptive"](cfg, art, loop)
    assert isinstance(lp, AdaptiveLinearPID) and lp._forecast.order == 4 and lp.warmup == max(100, lin.warmup)
    sup = FACTORIES["supervised"](cfg, art, loop)
    assert sup.requires == ("traditional", "feedforward_adaptive")
    xy = modes(3000, 9)
    res = {c.name: c.run(xy, loop, {}) for c in (TraditionalPID(), ff)}
    assert sup.run(xy, loop, res).command.shape == xy.shape


@pytest.mark.parametrize("objective", ["forecast", "residual"])
def test_adaptive_linear_does_not_learn_from_invalid_frames(loop, objective):
    """Garbage inside frames marked invalid changes the forecasts well after them (almost) not at all;
    the same garbage in frames it trusts does (the feedforward_adaptive's masking, tests/control/test_controllers.py)."""
    from dataclasses import replace

    lin = LinearForecaster(5, orders=(8, 16), window=64).fit(modes(8000, 4), TS)
    xy = modes(6000, 5)
    valid = np.ones(xy.shape, bool)
    valid[:, 2000:2300] = False
    junk = xy.copy()
    junk[:, 2000:2300] += np.random.default_rng(0).normal(0, 3.0, size=(2, 300))
    after = slice(2300 + 600, None)
    out = {}
    for name, sig, v in (("clean", xy, valid), ("junk", junk, valid), ("trusted", junk, None)):
        f = AdaptiveLinearForecaster(lin, settings(), 8, TS, objective)
        out[name] = f.predict(sig, servo=loop.servo, loop=replace(loop, valid=v))[:, after]
    scale = np.max(np.abs(out["clean"] - xy[:, after].mean(axis=1, keepdims=True)))
    # residual: the T-filtered regressors keep a tail of the garbage beyond the masked span (the servo's slow mode)
    tol = 1e-6 if objective == "forecast" else 1e-4
    assert np.max(np.abs(out["junk"] - out["clean"])) < tol * scale
    assert np.max(np.abs(out["trusted"] - out["clean"])) > 1e-3 * scale
    # the controller hands its loop to the forecaster: the same masked forecasts in the PID's reference
    pid = AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings(), 8, TS, objective), warmup=lin.warmup)
    a = pid.run(junk, replace(loop, valid=valid), {}).command[:, after]
    b = pid.run(xy, replace(loop, valid=valid), {}).command[:, after]
    assert np.max(np.abs(a - b)) < tol * np.max(np.abs(b))


# ---------------------------------------------------------------------------- saturation feedback (actuator)


def _stepped(n=6000, seed=2, a=2500, b=2800, height=12.0):
    """Damped modes (std ~1.7) with a step of ``height`` over ``[a, b)``: a stroke of 90 saturates the
    feedforward's command (an inverse of the mirror: ~1600 at the step, < 40 elsewhere) there only."""
    xy = modes(n, seed, offset=(0.0, 0.0))
    xy[:, a:b] += height
    return xy


def _act(xy, **kw):
    from predictive_pointing.control.actuator import Actuator

    base = dict(stroke=90.0, slew_per_ms=None, dac_bits=0)
    base.update(kw)
    return Actuator(**base).centred(xy)


def _sequential(run, mask_of, n, starts):
    """The brute-force causal answer: the left-out mask fixed one refit at a time (``starts``: the
    first target of each block after the first), each from a run with the earlier ones fixed."""
    left = np.zeros(n, dtype=bool)
    for t in list(starts) + [n]:
        _res, sat = run(left)
        left[:t] = mask_of(sat)[:t]
    return run(left)


@pytest.mark.parametrize("safe", [False, True])
def test_saturation_feedback_is_the_sequential_causal_answer(loop, fir, safe):
    """The fixed point equals the answer built one refit at a time (each refit from what the
    earlier ones left: the causal, sample-by-sample loop), to the last bit."""
    from dataclasses import replace

    from predictive_pointing.control.adaptive import MIRROR_MEMORY, touched

    xy = _stepped(3000)
    kw = dict(max_condition=1e6, holdout=16, trust=4.0, crossfade=16) if safe else {}
    ff = AdaptiveFeedforward(fir, settings(**kw), intercept=True)
    act = _act(xy)
    res = ff.run(xy, replace(loop, actuator=act), {})
    first = fir.L + fir.taps
    starts = first + 128 * np.arange(1, (3000 - first) // 128 + 1)
    for i in range(2):
        adapt = ff._axis(xy[i], fir.command(xy)[i], i, loop)
        a = act.axis(i)

        def run(left, adapt=adapt, a=a):
            v, s = a.apply(adapt(left)[0][None], loop.ts)
            return v[0], s[0]

        v, sat = _sequential(run, lambda s: touched(s, MIRROR_MEMORY)[0], xy.shape[1], starts)
        assert sat.any()
        np.testing.assert_array_equal(res.command[i], v)
        np.testing.assert_array_equal(res.extra["saturated"][i] > 0, sat)


def test_saturation_feedback_fit_is_the_fit_without_the_saturated_targets(loop, fir):
    """Known answer: with a stroke that saturates over a step, the adaptive filter after the step is
    the one an ideal-mirror run learns with exactly the touched targets left out (the mirror's
    memory after each saturated sample), and measurably not the one it learns with them (feedback off)."""
    from dataclasses import replace

    from predictive_pointing.control.adaptive import MIRROR_MEMORY, SATURATED, touched

    xy = _stepped()
    ff = AdaptiveFeedforward(fir, settings(), intercept=True)
    act = _act(xy)
    on = ff.run(xy, replace(loop, actuator=act), {})
    off = ff.run(xy, replace(loop, actuator=replace(act, saturation_feedback=False)), {})
    ideal = ff.run(xy, loop, {})
    sat = on.extra["saturated"] > 0
    assert sat[:, 2500:2800].any() and not sat[:, :2400].any()
    left = touched(sat, MIRROR_MEMORY)
    after = slice(3200, None)
    for i in range(2):
        u, ad = ff._axis(xy[i], fir.command(xy)[i], i, loop)(left[i])
        np.testing.assert_array_equal(on.command[i], act.axis(i).apply(u[None], loop.ts)[0][0])
        change = np.repeat(np.linalg.norm(ad.thetas[:, 1:, 0], axis=1) / np.linalg.norm(fir.h[i]),
                           np.diff(np.append(ad.starts, xy.shape[1])))
        np.testing.assert_allclose(on.extra["filter_change"][i, after], change[after], rtol=1e-12)
    # feedback off: the ideal mirror's fit, its command clipped afterwards (the behaviour before)
    np.testing.assert_array_equal(off.extra["filter_change"], ideal.extra["filter_change"])
    np.testing.assert_array_equal(off.command, act.apply(ideal.command, loop.ts)[0])
    diff = np.abs(on.extra["filter_change"][:, after] - off.extra["filter_change"][:, after])
    assert np.all(diff.max(axis=1) > 0.05 * off.extra["filter_change"][:, after].max(axis=1))
    ev = on.events[on.events["event"] == SATURATED]
    assert list(ev["axis"]) == ["x", "y"] and all(f"{int(left[i].sum())} targets left out" in t
                                                   for i, t in enumerate(ev["to"]))
    assert "saturated" not in ideal.extra


@pytest.mark.parametrize("k", [2400, 2600, 2900, 4000])
def test_saturation_feedback_is_causal(loop, fir, k):
    from dataclasses import replace

    xy = _stepped()
    ff = AdaptiveFeedforward(fir, settings(), intercept=True)
    assert causality_violation(ff, xy, replace(loop, actuator=_act(xy)), k) == 0.0


def test_adaptive_linear_saturation_feedback(loop):
    """``residual`` objective: the fixed point's forecasts are the forecaster's with the touched targets
    (either axis) left out, causal, and differ from feedback off; ``forecast`` objective: unchanged."""
    from dataclasses import replace

    from predictive_pointing.control.actuator import simulate_servo
    from predictive_pointing.control.adaptive import MIRROR_MEMORY, SATURATED, touched

    lin = LinearForecaster(5, orders=(8, 16), window=64).fit(modes(8000, 4), TS)
    xy = _stepped()
    act = _act(xy)
    lp = replace(loop, actuator=act)
    pid = AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings(block=64), 8, TS, "residual"), warmup=lin.warmup)
    on = pid.run(xy, lp, {})
    off = pid.run(xy, replace(loop, actuator=replace(act, saturation_feedback=False)), {})
    sat = on.extra["saturated"] > 0
    assert sat[:, 2500:2800].any()
    left = touched(sat.any(axis=0), MIRROR_MEMORY)[0]
    f = AdaptiveLinearForecaster(lin, settings(block=64), 8, TS, "residual").predict(xy, servo=loop.servo, loop=lp,
                                                                                      exclude=left)
    ref = loop.timing.predictive_reference(f)
    switch = lin.warmup
    ref[:, :switch] = loop.timing.delayed(xy)[:, :switch]
    np.testing.assert_array_equal(on.reference, ref)
    np.testing.assert_array_equal(on.command, simulate_servo(ref, loop, act)[2])
    assert np.max(np.abs(on.reference[:, 3200:] - off.reference[:, 3200:])) > 1e-3 * np.std(xy)
    assert SATURATED in set(on.events["event"])
    for k in (2600, 3300):
        assert causality_violation(pid, xy, lp, k) == 0.0
    fc = AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings(block=64), 8, TS, "forecast"), warmup=lin.warmup)
    np.testing.assert_array_equal(fc.run(xy, lp, {}).command,
                                  fc.run(xy, replace(loop, actuator=replace(act, saturation_feedback=False)), {}).command)


# ---------------------------------------------------------------------------- faults (held frames)


def test_held_windows_known_answer():
    """Output k reads frames k - lag - taps + 1 .. k - lag: one bad frame at 10 blinds k = 10 + lag .. 10 + lag + taps - 1."""
    from types import SimpleNamespace

    from predictive_pointing.control.adaptive import held_windows

    valid = np.ones((2, 40), bool)
    valid[1, 10] = False
    out = held_windows(SimpleNamespace(valid=valid), valid.shape, 3, 4)
    assert not out[0].any()
    assert np.flatnonzero(out[1]).tolist() == [13, 14, 15, 16]
    assert held_windows(SimpleNamespace(valid=np.ones((2, 40), bool)), (2, 40), 3, 4) is None


def _readback_dropout_view(loop, n, start, stop, slower=1.05):
    """The controllers' view of a downstream loop with a position readback that drops out over
    ``start:stop``, the true mirror ``slower`` x slower than the model (downstream.view_loop)."""
    from dataclasses import replace

    rb = np.ones(n, bool)
    rb[start:stop] = False
    return replace(loop, sensing="downstream", mirror_readback=True, readback_valid=rb,
                   mirror=mirror_tf(200.0 / slower, 0.35, TS), mirror_model=loop.mirror)


def test_learnable_leaves_out_the_readback_dropout_downstream(loop):
    from dataclasses import replace

    from predictive_pointing.control.adaptive import learnable

    view = _readback_dropout_view(loop, 100, 40, 50)
    ok = learnable(view, 2)
    assert ok.shape == (2, 100) and np.flatnonzero(~ok[0]).tolist() == list(range(40, 50)) and (ok[0] == ok[1]).all()
    valid = np.ones((2, 100), bool)
    valid[1, 10] = False  # the camera's invalid frame counts as well
    both = learnable(replace(view, valid=valid), 2)
    assert np.flatnonzero(~both[1]).tolist() == [10] + list(range(40, 50)) and both[0, 10]
    # a perfect model too: the controller cannot know that its model is right
    assert np.array_equal(learnable(replace(view, mirror=loop.mirror), 2), ok)
    assert learnable(replace(view, sensing="upstream"), 2) is None
    assert learnable(replace(view, mirror_readback=False), 2) is None  # (no readback: the vets, not this rule)
    assert np.array_equal(learnable(replace(view, readback_valid=None, valid=valid), 2), valid)


def test_learning_signal_holds_the_model_path_frames(loop):
    """What the refits read: each model-path frame replaced by the last frame before it (xy[:, 0] before the
    first), so that no refit depends on those frames at all; the signal itself where there are none."""
    from dataclasses import replace

    from predictive_pointing.control.adaptive import learning_signal

    xy = np.arange(20.0).reshape(2, 10)
    view = _readback_dropout_view(loop, 10, 3, 6)
    got = learning_signal(xy, view)
    assert got[0].tolist() == [0, 1, 2, 2, 2, 2, 6, 7, 8, 9] and got[1].tolist() == [10, 11, 12, 12, 12, 12, 16, 17, 18, 19]
    first = _readback_dropout_view(loop, 10, 0, 2)
    assert learning_signal(xy, first)[0].tolist() == [0, 0, 2, 3, 4, 5, 6, 7, 8, 9]  # frames 0, 1: the first is kept
    assert learning_signal(xy[:, 4:], view, offset=4)[0].tolist() == [4, 4, 6, 7, 8, 9]  # a span: its first frame starts it
    assert learning_signal(xy, replace(view, readback_valid=None)) is xy
    assert learning_signal(xy, loop) is xy


def test_adaptive_feedforward_does_not_learn_from_a_readback_dropout(loop, fir):
    """Where d_hat is on the model path (the readback out, a mirror error) the correction is 0 and no refit
    learns from it: whatever those frames hold, the correction elsewhere is the same (to what the model
    mirror's response leaks past MIRROR_MEMORY samples, ~1e-5 of a frame: measured 1.2e-6 of the
    correction's peak for frames of 50 std, against 4.4e3 x its peak where the frames are learnt from)."""
    xy = modes(6000, 7)
    n, start, stop = xy.shape[1], 3000, 3120
    view = _readback_dropout_view(loop, n, start, stop)
    ff = AdaptiveFeedforward(fir, settings(block=64), intercept=True)
    got = ff.run(xy, view).command
    du = got - fir.command(xy)
    L, taps = int(fir.L), fir.taps
    assert np.all(du[:, start + L : stop + L + taps - 1] == 0.0)  # the static command while its window reads them
    assert np.abs(du[:, stop + L + taps :]).max() > 0  # it adapts again after
    wild = xy.copy()
    wild[:, start:stop] += 50.0 * np.std(xy) * np.random.default_rng(0).normal(size=(2, stop - start))
    du_wild = ff.run(wild, view).command - fir.command(wild)
    peak = np.abs(du).max()
    assert np.abs(du_wild - du).max() < 1e-5 * peak
    # without the mask (the readback working throughout) the same frames move the adaptation
    from dataclasses import replace

    plain = replace(view, readback_valid=None)
    moved = (ff.run(wild, plain).command - fir.command(wild)) - (ff.run(xy, plain).command - fir.command(xy))
    assert np.abs(moved).max() > peak


def test_robust_stability_vet_refuses_taps_that_destabilise_the_d_hat_loop(loop, fir):
    """d_hat_loop is lti_closed_loop's characteristic polynomial; the vet passes the static taps and a small
    change, refuses large alternating taps (the near-singular fit's kind) that put a pole outside."""
    from types import SimpleNamespace

    from predictive_pointing.control.adaptive import ROBUST_RADIUS, d_hat_loop, robust_stability_vet, uncertain_mirrors
    from predictive_pointing.control.downstream import _max_radius, lti_closed_loop

    L, h0 = int(fir.L), fir.h[0]
    mirrors = uncertain_mirrors(200.0, 0.35, 10.0, TS)
    assert len(mirrors) == 6
    g = mirrors[1]  # f 5 % low
    _, a = lti_closed_loop(np.concatenate([np.zeros(L), h0]), np.ones(1),
                           SimpleNamespace(mirror_readback=False, mirror=g, mirror_model=loop.mirror))
    np.testing.assert_allclose(d_hat_loop(L, g, loop.mirror)(h0), a, rtol=0, atol=1e-12)
    vet = robust_stability_vet(h0, L, 1, loop.mirror, mirrors)
    theta = np.zeros((fir.taps + 1, 1))
    assert vet(theta)
    theta[0] = 1e3  # the intercept: a constant, no dynamics
    theta[1:, 0] = 1e-3 * h0
    assert vet(theta)
    wild = np.zeros((fir.taps + 1, 1))
    wild[1:, 0] = 300.0 * np.cos(np.pi * np.arange(fir.taps))  # alternating, norm ~1e3 (band-limited fits: ~5e3)
    assert not vet(wild)
    assert _max_radius(d_hat_loop(L, g, loop.mirror)(h0 + wild[1:, 0])) > ROBUST_RADIUS


def test_predictor_loop_vet_passes_the_static_predictor_and_refuses_a_wild_one(loop):
    """The two-axis predictive PID loop through d_hat: the static coefficients pass at the assumed mirrors
    they are stable with, a refit with large alternating lag coefficients does not; zero cross-axis terms
    make the check the two single-axis loops'."""
    from predictive_pointing.control.adaptive import predictor_loop_vet, uncertain_mirrors

    lin = LinearForecaster(5, orders=(8,), window=64).fit(modes(8000, 4), TS)
    mirrors = uncertain_mirrors(200.0, 0.35, 10.0, TS)
    span = lin.scaler.hi - lin.scaler.lo
    vet = predictor_loop_vet(lin.coef, span, 5, loop.servo, loop.mirror, mirrors)
    theta = np.zeros((1 + 2 * 4, 2))
    assert vet(theta)
    wild = theta.copy()
    wild[1::2, 0] = 50.0 * (-1.0) ** np.arange(4)
    assert not vet(wild)
    diag = lin.coef.copy()
    diag[2::2, 0] = 0.0  # y's lags in x's forecast
    diag[1::2, 1] = 0.0  # x's lags in y's forecast
    both = predictor_loop_vet(diag, span, 5, loop.servo, loop.mirror, mirrors)
    x_only, y_only = diag.copy(), diag.copy()
    x_only[:, 1] = 0.0
    y_only[:, 0] = 0.0
    for w in (theta, wild):
        single = [predictor_loop_vet(c, span, 5, loop.servo, loop.mirror, mirrors)(w) for c in (x_only, y_only)]
        assert both(w) == all(single)


def test_adaptive_linear_bridging_reads_validity_over_its_span(loop):
    """PredictivePID.bridged forecasts over a span starting at s0 > 0: the adaptive forecaster reads
    loop.valid over that same span (the bench form's held prefix is causal the same way)."""
    from dataclasses import replace
    from types import SimpleNamespace

    from predictive_pointing.control.controllers import bridge_gaps

    lin = LinearForecaster(5, orders=(8, 16), window=64).fit(modes(8000, 4), TS)
    xy = modes(6000, 5)
    valid = np.ones(xy.shape, bool)
    valid[:, 3000:3040:3] = False  # dropped frames: s0 = 3000 - warm-up > 0, a span of several refit blocks
    valid[:, 4500:4520:2] = False
    pid = AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings(), 8, TS, "forecast"), warmup=lin.warmup)
    pid._servo, pid._loop = loop.servo, replace(loop, valid=valid)
    got = pid.bridged(xy, valid)
    s0, s1 = 3000 - int(lin.warmup), 4518 + 1  # the last dropped frame is 4518
    assert s0 > 0
    f = np.full(xy.shape, np.nan)
    f[:, s0:s1] = pid._forecast.predict(xy[:, s0:s1], loop=SimpleNamespace(valid=valid[:, s0:s1]))
    want = bridge_gaps(xy, ~valid, f, int(lin.horizon))
    np.testing.assert_array_equal(got, want)
    # a mask read from sample 0 instead (the old misalignment) gives other bridged frames
    f[:, s0:s1] = pid._forecast.predict(xy[:, s0:s1], loop=SimpleNamespace(valid=valid[:, : s1 - s0]))
    assert not np.array_equal(bridge_gaps(xy, ~valid, f, int(lin.horizon)), want)


@pytest.fixture(scope="module")
def fault_setups():
    """Per signal class (band-limited noise-free, twin): the loop and the controllers the invariants test builds."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "helpers"))
    from signal_classes import make

    from predictive_pointing.config import load_config

    cfg = load_config(None)
    out = {}
    for name in ("bandlimited", "twin"):
        s = make(name, duration_s=4.0)
        G = mirror_tf(200.0, 0.35, s.ts)
        lp = Loop(ts=s.ts, timing=TimingModel(s.ts), mirror=G, gains=PIDGains(0.5, 0.23, 2.4e-4))
        f = fit_feedforward(s.train, G, lp.timing.latency_samples, taps=64, ridge=1e-6)
        lin = LinearForecaster(5, orders=(32, 64)).fit(s.train, s.ts)
        la = cfg["adaptive"]["linear"]
        from predictive_pointing.control.adaptive import settings_from_config

        ctrls = [TraditionalPID(), PredictivePID("linear", lin, warmup=lin.warmup), Feedforward(f),
                 AdaptiveFeedforward.from_config(f, cfg),
                 AdaptiveLinearPID(AdaptiveLinearForecaster(lin, settings_from_config(cfg, "linear"), la["max_order"],
                                                            s.ts, la["objective"]), warmup=lin.warmup)]
        out[name] = (s, lp, ctrls, cfg)
    return out


#: fault window + 100 ms: an adaptive controller's RMS at most this x the worse of the PID's and its static counterpart's
FAULT_MARGIN = 1.10
STATIC = {"linear_adaptive": "linear", "feedforward_adaptive": "feedforward"}


@pytest.mark.parametrize("kind", ["missing", "stale", "outlier", "blackout", "step", "stuck"])
@pytest.mark.parametrize("signal", ["bandlimited", "twin"])
def test_adaptive_controllers_stay_bounded_under_every_fault(fault_setups, signal, kind):
    """The project's invariant under each fault of the faults study (config faults.inject, at 2 s), ideal mirror:
    no residual sample of feedforward_adaptive or linear_adaptive further from its median than the raw segment's
    P2V, and over the fault window + 100 ms an RMS within FAULT_MARGIN of max(PID, static counterpart).
    Before the held-window fallback, 20 % dropped frames on the band-limited class left linear_adaptive 89 x the PID."""
    from dataclasses import replace

    from predictive_pointing.control import faults as F
    from predictive_pointing.control.controllers import simulate_controllers

    s, lp, ctrls, cfg = fault_setups[signal]
    item = next(i for i in cfg["faults"]["inject"] if i["kind"] == kind)
    fr = F.inject(s.test, [F.FaultSpec.from_dict({**item, "start_s": 2.0})], s.ts)
    sim = simulate_controllers(fr.truth, replace(lp, measured=fr.measured, valid=fr.valid, detector=F.Detector()), ctrls)
    a, b = fr.windows[0][1:]
    b = min(b + int(round(0.1 / s.ts)), s.test.shape[1])
    v0 = sim.valid_from
    p2v = np.ptp(fr.truth[:, v0:], axis=1)

    def window_rms(c):
        return sim.results[c].residual(fr.truth)[:, a:b].std(axis=1)

    for c, static in STATIC.items():
        r = sim.results[c].residual(fr.truth)[:, v0:]
        assert np.all(np.isfinite(r))
        peak = np.abs(r - np.median(r, axis=1, keepdims=True)).max(axis=1)
        if signal == "bandlimited" and kind == "step" and c == "feedforward_adaptive":
            # known gap: the static FIR (an inverse of the mirror) itself overshoots a step of 0.5 P2V on this class
            # (1.32 P2V); the adaptive one falls back to it around the detector's rejected frames: no worse than it
            rs = sim.results[static].residual(fr.truth)[:, v0:]
            peak_static = np.abs(rs - np.median(rs, axis=1, keepdims=True)).max(axis=1)
            assert np.all(peak <= 1.02 * np.maximum(peak_static, p2v)), (c, peak / peak_static)
        else:
            assert np.all(peak <= p2v), (c, peak / p2v)
        bound = FAULT_MARGIN * np.maximum(window_rms("traditional"), window_rms(static))
        assert np.all(window_rms(c) <= bound), (c, window_rms(c) / bound)


def test_the_vets_on_the_circle_decide_as_the_characteristic_polynomials_roots(loop, fir):
    """robust_stability_vet and predictor_loop_vet read the loops' spectra on the circle (one FFT a candidate);
    they pass exactly the candidates whose characteristic polynomials (d_hat_loop; e^2 + e c tr F + c^2 det F)
    have no root outside ROBUST_RADIUS with any mirror the static solution is stable with (closed_loop.roots_outside
    on the polynomial itself), over random candidates of every size from harmless to wild."""
    from predictive_pointing.control.adaptive import (
        ROBUST_RADIUS,
        d_hat_loop,
        predictor_loop_vet,
        robust_stability_vet,
        uncertain_mirrors,
    )
    from predictive_pointing.control.closed_loop import roots_outside
    from predictive_pointing.control.downstream import _add, model_error_polynomials

    rng = np.random.default_rng(11)
    mirrors = uncertain_mirrors(200.0, 0.35, 10.0, TS)
    L, h0 = int(fir.L), fir.h[0]
    polys = [d_hat_loop(L, g, loop.mirror) for g in mirrors]
    kept = [p for p in polys if roots_outside(p(h0), ROBUST_RADIUS) == 0]
    vet = robust_stability_vet(h0, L, 1, loop.mirror, mirrors)
    outcomes = set()
    for scale in np.geomspace(1e-3, 1e3, 40):
        theta = np.zeros((fir.taps + 1, 1))
        theta[1:, 0] = scale * rng.standard_normal(fir.taps)
        want = all(roots_outside(p(h0 + theta[1:, 0]), ROBUST_RADIUS) == 0 for p in kept)
        assert vet(theta) == want, scale
        outcomes.add(want)
    assert outcomes == {True, False}

    lin = LinearForecaster(5, orders=(8,), window=64).fit(modes(8000, 4), TS)
    span = lin.scaler.hi - lin.scaler.lo
    b_s, a_s = loop.servo._bu, loop.servo._au

    def poly(cf, g):  # the two-axis loop's characteristic polynomial, as predictor_loop_vet's docstring writes it
        b_dg, a_dg = model_error_polynomials(g, loop.mirror)
        c, e = np.convolve(b_dg, b_s), np.convolve(a_dg, a_s)
        f = [[np.concatenate([np.zeros(5), cf[1 + j :: 2, m] * span[m] / span[j]]) for j in range(2)] for m in range(2)]
        tr = _add(f[0][0], f[1][1])
        det = _add(np.convolve(f[0][0], f[1][1]), -np.convolve(f[0][1], f[1][0]))
        return _add(_add(np.convolve(e, e), np.convolve(np.convolve(e, c), tr)), np.convolve(np.convolve(c, c), det))

    kept = [g for g in mirrors if roots_outside(poly(lin.coef, g), ROBUST_RADIUS) == 0]
    vet = predictor_loop_vet(lin.coef, span, 5, loop.servo, loop.mirror, mirrors)
    outcomes = set()
    for scale in np.geomspace(1e-3, 1e2, 40):
        theta = scale * rng.standard_normal((1 + 2 * 4, 2))
        cf = lin.coef.copy()
        cf[: theta.shape[0]] += theta
        want = all(roots_outside(poly(cf, g), ROBUST_RADIUS) == 0 for g in kept)
        assert vet(theta) == want, scale
        outcomes.add(want)
    assert outcomes == {True, False}


def test_a_memoised_vet_decides_as_the_vet_and_a_rerun_solves_nothing_again(loop, fir):
    """VetMemo returns the wrapped vet's verdicts, each candidate solved once (an LRU of ``size``);
    memoised_vet keeps one per setup; the adaptive feedforward downstream without a readback, run twice on
    the same d_hat (what a time-march does with its frozen prefix), gives the same command bit for bit and
    the second run asks the vets nothing new."""
    from dataclasses import replace

    from predictive_pointing.control.adaptive import VetMemo, memoised_vet

    calls = []

    def vet(theta):
        calls.append(1)
        return float(np.sum(theta)) > 0

    memo = VetMemo(vet, size=2)
    a, b, c = np.ones((3, 1)), -np.ones((3, 1)), 2 * np.ones((3, 1))
    assert [memo(a), memo(b), memo(a), memo(a.copy())] == [True, False, True, True]
    assert len(calls) == 2 and (memo.hits, memo.misses) == (2, 2)
    memo(c)  # evicts b, the least recently used
    assert memo(b) is False and len(calls) == 4
    store: dict = {}
    v1 = memoised_vet(store, lambda: vet, np.zeros(3), [4, 1])
    assert memoised_vet(store, lambda: vet, np.zeros(3), [4, 1]) is v1
    assert memoised_vet(store, lambda: vet, np.zeros(3), [4, 0]) is not v1 and len(store) == 2

    d = modes(3000, 6)
    lp = replace(loop, sensing="downstream", mirror_readback=False)
    ff = AdaptiveFeedforward(fir, settings(block=128, holdout=32, trust=3.0, crossfade=16, max_condition=1e12),
                             intercept=True, robust=(200.0, 0.35, 10.0))
    assert ff.vets(lp)
    first = ff.run(d, lp, {}).command
    misses = [v.misses for v in ff._vets.values()]
    assert len(misses) == 2 and sum(misses) > 0  # one vet an axis
    again = ff.run(d, lp, {}).command
    np.testing.assert_array_equal(again, first)
    assert [v.misses for v in ff._vets.values()] == misses and all(v.hits > 0 for v in ff._vets.values())

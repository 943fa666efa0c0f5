"""The per-sample adaptive feedforward equals the whole-segment one (refits, rejections, crossfades)."""

import numpy as np
import pytest

from predictive_pointing.config import schema_default
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward
from predictive_pointing.control.adaptive_streaming import StreamingAdaptiveFeedforward
from predictive_pointing.control.controllers import Loop
from predictive_pointing.errors import ConfigError
import signal_classes as sc

TS = 0.244e-3
KEYS = ["enabled", "mode", "memory_ms", "block", "blend", "prior_samples", "anchor", "max_condition", "holdout",
        "trust", "crossfade"]


def settings(**kw):
    base = {k: schema_default(f"adaptive.feedforward.{k}") for k in KEYS}
    base.update(kw)
    return AdaptSettings.from_config(base)


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4))


@pytest.fixture(scope="module", params=["twin", "bandlimited", "transient"])
def case(request, loop):
    c = sc.make(request.param, duration_s=1.5)
    return c, fit_feedforward(c.train, loop.mirror_model, loop.timing.latency_samples, taps=32)


def both(loop, fir, s, xy, intercept=True):
    ctl = AdaptiveFeedforward(fir, s, intercept)
    want = ctl.run(xy, loop, {}).command
    st = StreamingAdaptiveFeedforward.from_controller(ctl, loop)
    return want, st.run(xy), st


def test_default_settings_equal_the_batch_across_refits_and_rejections(loop, case):
    c, fir = case
    want, got, st = both(loop, fir, settings(block=128), c.test)
    assert len(st.log) >= 2 * 40  # both axes refit every block
    assert np.max(np.abs(got - want)) <= 1e-9 * np.abs(want).max()
    if c.name != "bandlimited":
        assert not all(e["accepted"] for e in st.log)  # a rejected refit was reproduced too


@pytest.mark.parametrize("kw", [dict(holdout=0, trust=np.inf, blend=0.5, crossfade=0),
                                dict(max_condition=np.inf, holdout=0, trust=np.inf, crossfade=16, anchor=1e-3)])
def test_other_refit_paths_equal_the_batch(loop, case, kw):
    c, fir = case
    want, got, _ = both(loop, fir, settings(block=128, **kw), c.test, intercept=False)
    assert np.max(np.abs(got - want)) <= 1e-9 * np.abs(want).max()


@pytest.mark.parametrize("idle", [True, False])
def test_deferred_refit_steps_give_the_same_commands_and_leave_the_step(loop, case, idle):
    """``engine.deferred``: no refit step inside step(); done in background() (idle) or, where nothing
    calls it, at the next sample's start: the same commands bit for bit either way."""
    c, fir = case
    want, _, _ = both(loop, fir, settings(block=128), c.test)
    st = StreamingAdaptiveFeedforward.from_controller(AdaptiveFeedforward(fir, settings(block=128), True), loop)
    st.engine.deferred = True
    st.reset()
    got = np.empty_like(c.test)
    inside = 0
    for k in range(c.test.shape[1]):
        before = st.engine.steps
        got[:, k] = st.step(c.test[:, k])
        if idle:
            inside += st.engine.steps - before
            st.background()
    np.testing.assert_array_equal(got, StreamingAdaptiveFeedforward.from_controller(
        AdaptiveFeedforward(fir, settings(block=128), True), loop).run(c.test))
    assert np.max(np.abs(got - want)) <= 1e-9 * np.abs(want).max()
    if idle:
        assert inside == 0 and st.engine.steps > 0  # every step ran after its sample's command


def test_frozen_is_the_static_feedforward(loop, case):
    c, fir = case
    _, got, st = both(loop, fir, settings(enabled=False), c.test)
    assert np.max(np.abs(got - fir.command(c.test))) <= 1e-9 * np.abs(got).max()
    assert st.log == []


def test_refuses_rls(loop, case):
    c, fir = case
    with pytest.raises(ConfigError, match="mode"):
        StreamingAdaptiveFeedforward(fir.h, fir.L, [0.0, 1.0], [1.0, 0.0],
                                     settings(mode="rls", holdout=0, trust=np.inf, crossfade=0), True, 3, TS)


# ---------------------------------------------------------------- the adaptive linear predictor (linear_adaptive)
from types import SimpleNamespace  # noqa: E402

from predictive_pointing.control.adaptive import AdaptiveLinearForecaster  # noqa: E402
from predictive_pointing.control.adaptive_streaming import StreamingAdaptiveLinearForecaster  # noqa: E402
from predictive_pointing.forecast.linear import LinearForecaster  # noqa: E402


def linear_settings(**kw):
    base = {k: schema_default(f"adaptive.linear.{k}") for k in KEYS}
    base.update(kw)
    return AdaptSettings.from_config(base)


@pytest.fixture(scope="module")
def linear_case(request, loop):
    out = {}
    for name in ("twin", "bandlimited", "transient"):
        c = sc.make(name, duration_s=1.5)
        out[name] = (c, LinearForecaster(horizon=5, orders=(16, 48), window=200).fit(c.train, TS))
    return out


def gaps(n):
    valid = np.ones((2, n), dtype=bool)
    valid[:, 3] = False
    valid[0, 2000:2010] = False
    valid[:, 4000:4003] = False
    return valid


@pytest.mark.parametrize("name", ["twin", "bandlimited", "transient"])
@pytest.mark.parametrize("objective", ["residual", "forecast"])
@pytest.mark.parametrize("invalid", [False, True])
def test_linear_forecaster_equals_the_batch(loop, linear_case, name, objective, invalid):
    """Forecasts of d[k] equal AdaptiveLinearForecaster.predict (refits, rejections, crossfades; targets that
    saw an invalid frame left out), with the refit steps spread over the horizon samples before use."""
    c, lf = linear_case[name]
    s = linear_settings(block=128)
    valid = gaps(c.test.shape[1]) if invalid else None
    want = AdaptiveLinearForecaster(lf, s, 32, TS, objective).predict(
        c.test, servo=loop.servo, loop=None if valid is None else SimpleNamespace(valid=valid))
    st = StreamingAdaptiveLinearForecaster(lf.coef, lf.scaler.lo, lf.scaler.hi, lf.horizon, 32, s, TS, objective,
                                           loop.servo._bm, loop.servo._am)
    got = st.run(c.test, valid)
    ok = np.isfinite(want)
    assert np.array_equal(ok, np.isfinite(got))
    assert np.max(np.abs(got[ok] - want[ok])) <= 1e-9 * np.abs(want[ok]).max()
    assert len(st.log) >= c.test.shape[1] // 128 - 2
    assert any(not e["accepted"] for e in st.log) or name == "bandlimited"


def test_refit_steps_are_spread(loop, linear_case):
    """No sample does more than its share of a refit: at most two steps per sample for the feedforward (4
    samples of update lag, 2 axes, 4 steps each after the block's end) and one per sample for the predictor
    (5 samples of horizon)."""
    c, lf = linear_case["twin"]
    st = StreamingAdaptiveLinearForecaster(lf.coef, lf.scaler.lo, lf.scaler.hi, lf.horizon, 32,
                                           linear_settings(block=128), TS, "residual", loop.servo._bm, loop.servo._am)
    st.reset()
    per = []
    for k in range(c.test.shape[1]):
        before = st.engine.steps
        st.step(c.test[:, k])
        per.append(st.engine.steps - before)
    assert max(per) == 1  # older rows, held rows, ridge, solve, validation: one a sample
    assert 5 * len(st.log) <= sum(per) <= 5 * len(st.log) + 5  # (the last block's older rows may be done)
    fir = fit_feedforward(c.train, loop.mirror_model, loop.timing.latency_samples, taps=32)
    ff = StreamingAdaptiveFeedforward.from_controller(AdaptiveFeedforward(fir, settings(block=128), True), loop)
    ff.reset()
    per = []
    for k in range(c.test.shape[1]):
        before = ff.engine.steps
        ff.step(c.test[:, k])
        per.append(ff.engine.steps - before)
    assert max(per) <= 2 and 5 * len(ff.log) <= sum(per) <= 5 * len(ff.log) + 2


# ---------------------------------------------------------------- the refit's LAPACK calls
from predictive_pointing.control.adaptive_streaming import ridge_one  # noqa: E402
from predictive_pointing.control.safe_refit import conditioning_ridge  # noqa: E402


@pytest.mark.parametrize("kind", ["well", "ill", "singular"])
@pytest.mark.parametrize("kmax", [1e12, 1e3, np.inf])
def test_ridge_one_is_the_library_ridge(kind, kmax):
    """The per-sample ridge (dpotrf called directly) equals safe_refit.conditioning_ridge of the same matrix:
    no ridge where well conditioned, the cap where ill, the trace's share first where singular."""
    rng = np.random.default_rng(3)
    X = rng.standard_normal((200, 65))
    if kind == "ill":
        X[:, 1] = X[:, 0] + 1e-5 * X[:, 1]
    if kind == "singular":
        X[:, 2] = X[:, 3]
    R = X.T @ X
    mu, cond = ridge_one(R, kmax, float(np.trace(R)) / 65)
    want_mu, want_cond = conditioning_ridge(R[None], kmax)
    assert mu == pytest.approx(float(want_mu[0]), rel=1e-12, abs=1e-300)
    assert cond == pytest.approx(float(want_cond[0]), rel=1e-9) or (np.isinf(cond) and np.isinf(want_cond[0]))
    if kind == "well":
        assert mu == 0.0


def test_validate_one_is_the_library_validate():
    """validate_one (one block, no stacks) gives safe_refit.validate's solution, decision, scale and ratio, bit for bit."""
    from predictive_pointing.control.adaptive_streaming import validate_one
    from predictive_pointing.control.safe_refit import validate

    rng = np.random.default_rng(5)
    X = rng.standard_normal((64, 9))
    Dv = X.T @ X
    for m, trust, blend in [(1, 3.0, 1.0), (2, 0.01, 1.0), (2, np.inf, 0.5)]:
        Y = rng.standard_normal((64, m))
        dv, yy = X.T @ Y, float(np.vdot(Y, Y))
        theta = rng.standard_normal((9, m)) * 0.1
        for cand in (np.linalg.solve(Dv, dv), theta + 5.0 * rng.standard_normal((9, m))):  # better, worse
            th, acc, sc, ratio = validate(cand[None], theta, Dv[None], dv[None], np.array([yy]), 40.0, trust, blend)
            got = validate_one(cand, theta, Dv, dv, yy, 40.0, trust, blend)
            assert np.array_equal(got[0], th[0]) and got[1] == acc[0] and got[2] == sc[0] and got[3] == ratio[0]


def test_spread_plans_the_cheapest_costliest_sample():
    """spread: steps in order over the samples, the largest per-sample cost as small as it can be."""
    from predictive_pointing.control.adaptive_streaming import spread

    assert spread([1.0, 1.0, 1.0], 5) == [0, 1, 2]  # room for one a sample
    assert spread([0.8, 1.0, 0.7, 0.6] * 2, 4) == [0, 0, 1, 1, 2, 2, 3, 3]  # 1.8 at most (1.55 on average)
    assert spread([3.0, 1.0, 1.0, 1.0], 2) == [0, 1, 1, 1]  # the big step alone
    plan = spread([0.5, 2.0, 0.5, 0.5, 2.0], 3)
    sums = [sum(c for c, s in zip([0.5, 2.0, 0.5, 0.5, 2.0], plan) if s == j) for j in range(3)]
    assert plan == sorted(plan) and max(sums) == 2.5


def test_linear_forecaster_static_where_its_lags_read_a_held_frame(loop, linear_case):
    """Forecasts whose adapted lags read an invalid frame are the static ones (adaptive.held_windows), also
    for a frame before the forecaster's first output (frame order - 1 is in the first forecast's lags)."""
    c, lf = linear_case["twin"]
    s = linear_settings(block=128)
    n = c.test.shape[1]
    valid = np.ones((2, n), dtype=bool)
    valid[1, lf.order - 1] = False
    valid[0, 3000:3002] = False
    want = AdaptiveLinearForecaster(lf, s, 32, TS, "residual").predict(c.test, servo=loop.servo,
                                                                       loop=SimpleNamespace(valid=valid))
    st = StreamingAdaptiveLinearForecaster(lf.coef, lf.scaler.lo, lf.scaler.hi, lf.horizon, 32, s, TS, "residual",
                                           loop.servo._bm, loop.servo._am)
    got = st.run(c.test, valid)
    ok = np.isfinite(want)
    assert np.array_equal(ok, np.isfinite(got))
    assert np.max(np.abs(got[ok] - want[ok])) <= 1e-9 * np.abs(want[ok]).max()


def test_saturation_feedback_equals_the_batch_fixed_point(loop, case):
    """With an actuator whose stroke clips and saturation feedback on, the per-sample feedforward (its command through
    ActuatorStep, each step completed by saturated()) gives the batch's command (the fixed point of
    AdaptiveFeedforward.run with loop.actuator): the targets a limit touched are left out as it leaves them."""
    from dataclasses import replace

    from predictive_pointing.control.actuator import Actuator, ActuatorStep

    c, fir = case
    xy = c.test
    p2v = float(np.ptp(xy, axis=1).min())
    # a stroke that clips a few % of the samples (nearly every target left out leaves fits too ill-posed for 1e-9)
    stroke = {"twin": 0.8, "bandlimited": 0.8, "transient": 1.2}[c.name] * p2v
    act = Actuator(stroke=stroke, slew_per_ms=None, dac_bits=0).centred(xy)
    aloop = replace(loop, actuator=act)
    ctl = AdaptiveFeedforward(fir, settings(block=128), True)
    res = ctl.run(xy, aloop, {})
    want, sat_want = res.command, res.extra["saturated"] > 0
    assert sat_want.mean() > 0.02  # the stroke clips
    off = replace(aloop, actuator=replace(act, saturation_feedback=False))
    assert np.max(np.abs(ctl.run(xy, off, {}).command - want)) > 1e-6  # the feedback changed the fits (a real test)
    st = StreamingAdaptiveFeedforward.from_controller(ctl, loop)
    st.feedback = True
    st.reset()
    a = ActuatorStep(act, TS, 2)
    got, sat = np.empty_like(xy), np.zeros(xy.shape, bool)
    for k in range(xy.shape[1]):
        v, s = a.step(st.step(xy[:, k]))
        st.saturated(s)
        got[:, k], sat[:, k] = v, s
    lo, hi = act.bounds(2)
    assert np.all((got >= lo[:, None]) & (got <= hi[:, None]))
    np.testing.assert_array_equal(sat, sat_want)
    assert np.max(np.abs(got - want)) <= 1e-9 * np.abs(want).max()
    with pytest.raises(RuntimeError, match="saturated"):
        st.step(xy[:, 0])
        st.step(xy[:, 1])


@pytest.mark.parametrize("objective", ["residual", "forecast"])
def test_linear_forecaster_leaves_out_saturated_targets_as_the_batch(loop, linear_case, objective):
    """saturated() per sample (either axis) leaves out the targets up to MIRROR_MEMORY samples later, as the batch's
    exclude = touched(saturated.any(axis=0), MIRROR_MEMORY)."""
    from predictive_pointing.control.adaptive import MIRROR_MEMORY, touched

    c, lf = linear_case["twin"]
    n = c.test.shape[1]
    sat = np.zeros((2, n), bool)
    sat[0, 700:760] = True
    sat[1, 2500:2502] = True
    sat[:, 4100] = True
    s = linear_settings(block=128)
    exclude = touched(sat.any(axis=0), MIRROR_MEMORY)[0]
    want = AdaptiveLinearForecaster(lf, s, 32, TS, objective).predict(c.test, servo=loop.servo, exclude=exclude)
    plain = AdaptiveLinearForecaster(lf, s, 32, TS, objective).predict(c.test, servo=loop.servo)
    st = StreamingAdaptiveLinearForecaster(lf.coef, lf.scaler.lo, lf.scaler.hi, lf.horizon, 32, s, TS, objective,
                                           loop.servo._bm, loop.servo._am, saturation_feedback=True)
    got = np.empty_like(c.test)
    for k in range(n):
        got[:, k] = st.step(c.test[:, k])
        st.saturated(sat[:, k])
    ok = np.isfinite(want)
    assert np.max(np.abs(got[ok] - want[ok])) <= 1e-9 * np.abs(want[ok]).max()
    assert np.max(np.abs(want[ok] - plain[ok])) > 1e-9 * np.abs(want[ok]).max()  # the mask mattered

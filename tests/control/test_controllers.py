"""The controller interface: causal contract, run order, and the LTI paths against ServoLoop."""

import numpy as np
import pytest

from predictive_pointing.control import FeedforwardFIR, PIDGains, ServoLoop, TimingModel, fit_feedforward, mirror_tf, pid_tf
from predictive_pointing.control.controllers import (
    Controller,
    Feedforward,
    Loop,
    PredictivePID,
    Result,
    TraditionalPID,
    causality_violation,
    run_order,
    simulate_controllers,
)
from predictive_pointing.errors import ConfigError
from predictive_pointing.forecast.persistence import PersistenceForecaster

from schema_defaults import assert_schema_defaults  # noqa: E402 (tests/helpers)

TS = 0.244e-3
N = 4000


def signal(seed=0, n=N):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    return np.vstack([3 + np.sin(2 * np.pi * 23 * t), -1 + 0.5 * np.cos(2 * np.pi * 41 * t)]) + 0.01 * rng.normal(size=(2, n))


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.2, 2e-4))


@pytest.fixture(scope="module")
def feedforward(loop):
    return Feedforward(fit_feedforward(signal(1), loop.mirror_model, loop.timing.latency_samples, taps=16))


def test_lags_follow_the_timing_model(loop, feedforward):
    assert TraditionalPID().lag(loop) == 2  # d(k - 2.46 samples) interpolates d[k-3], d[k-2]
    assert PredictivePID("persistence", PersistenceForecaster(5)).lag(loop) == 5
    assert feedforward.lag(loop) == loop.timing.latency_samples == 4


@pytest.mark.parametrize("k", [500, 1777, 3999])
def test_every_controller_is_causal(loop, feedforward, k):
    xy = signal()
    for c in (TraditionalPID(), PredictivePID("persistence", PersistenceForecaster(5)), feedforward):
        assert causality_violation(c, xy, loop, k) == 0.0, c.name


def test_causality_check_catches_a_look_ahead(loop):
    class Peeking(Controller):
        name = "peeking"

        def lag(self, loop):
            return 4  # claims 4, but uses d[k - 3]

        def run(self, xy, loop, done):
            u = np.zeros_like(xy)
            u[:, 3:] = xy[:, :-3]
            return Result(command=u, mirror=u)

    assert causality_violation(Peeking(), signal(), loop, 1000) > 0.0


def test_lti_paths_equal_the_servo_loop(loop, feedforward):
    xy = signal(2)
    servo = ServoLoop(mirror_tf(200.0, 0.35, TS), pid_tf(loop.gains, TS))
    m_ref, u_ref = servo.simulate(TimingModel(TS).delayed(xy))
    res = TraditionalPID().run(xy, loop, {})
    np.testing.assert_allclose(res.mirror, m_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.command, u_ref, rtol=0, atol=1e-12)
    ff = feedforward.run(xy, loop, {})
    np.testing.assert_allclose(ff.mirror, feedforward.fir.mirror(xy, loop.mirror), atol=1e-12)


def test_predictive_pid_follows_traditional_during_warmup(loop):
    xy = signal(3)
    f = PersistenceForecaster(5).predict(xy)
    sim = simulate_controllers(xy, loop, [TraditionalPID(), PredictivePID("persistence", f, warmup=300)])
    a, b = sim.results["traditional"], sim.results["persistence"]
    np.testing.assert_allclose(a.reference[:, :300], b.reference[:, :300])
    assert not np.allclose(a.reference[:, 300:], b.reference[:, 300:])
    assert sim.valid_from == 300 + sim.settle and sim.settle > 0


def test_run_order_puts_requirements_first_and_refuses_cycles():
    class Needs(Controller):
        def __init__(self, name, requires=()):
            self.name, self.requires = name, tuple(requires)

        def lag(self, loop):
            return 4

        def run(self, xy, loop, done):  # pragma: no cover - not run here
            raise AssertionError

    order = run_order([Needs("sup", ["a", "b"]), Needs("a"), Needs("b", ["a"])])
    assert [c.name for c in order] == ["a", "b", "sup"]
    with pytest.raises(ConfigError, match="circular"):
        run_order([Needs("a", ["b"]), Needs("b", ["a"])])
    with pytest.raises(ConfigError, match="not configured"):
        run_order([Needs("a", ["zzz"])])
    with pytest.raises(ConfigError, match="twice"):
        run_order([Needs("a"), Needs("a")])


def test_check_lag_refuses_a_learned_controller_that_sees_the_future(loop):
    fir = FeedforwardFIR(h=np.ones((2, 4)) / 4, L=2, ts=TS)
    with pytest.raises(ConfigError, match="k - 4"):
        Feedforward(fir).check_lag(loop)


def test_loop_refuses_a_mirror_at_another_sample_time():
    with pytest.raises(ConfigError, match="dt"):
        Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, 2 * TS), gains=PIDGains(0.5, 0.1))


def test_loop_defaults_are_the_schemas():
    """sensing and the relaxation settings default to the schema's; the other defaults are no config keys."""
    assert_schema_defaults(Loop, {"sensing": "control.sensing", "relax_tol": "control.relaxation.tol",
                                  "relax_max_iter": "control.relaxation.max_iter", "mirror_readback": "control.mirror_readback"},
                           not_config={"mirror_model", "noise", "residual_gains", "measured", "valid", "detector", "actuator",
                                       "readback_noise", "readback_valid"})


def test_result_refuses_an_extra_that_is_not_per_axis():
    """Extras are saved and plotted per axis: a (n,) array is refused where it is made, naming it."""
    u = np.zeros((2, 5))
    Result(command=u, mirror=u, extra={"ok": np.ones((2, 5))})
    with pytest.raises(ValueError, match=r"extra\['f_hz'\].*\(2, 5\).*\(5,\)"):
        Result(command=u, mirror=u, extra={"f_hz": np.ones(5)})


# ---- sensor faults and the actuator (control.faults, control.actuator) ----------------------------
from dataclasses import replace  # noqa: E402

from predictive_pointing.control import faults as F  # noqa: E402
from predictive_pointing.control.actuator import Actuator  # noqa: E402
from predictive_pointing.control.controllers import frames_seen  # noqa: E402
from predictive_pointing.control.feedforward import mirror_filter  # noqa: E402
from predictive_pointing.forecast.linear import LinearForecaster  # noqa: E402


class PlainCommand(Controller):
    """A controller that knows nothing of faults: the simulation holds its input and applies the actuator
    (it may read ``loop.valid``)."""

    name = "plain"

    def lag(self, loop):
        return 4

    def run(self, xy, loop, done):
        assert loop.actuator is None and np.all(np.isfinite(xy))
        u = np.empty_like(xy)
        u[:, 4:], u[:, :4] = xy[:, :-4], xy[:, :1]
        return Result(command=u, mirror=mirror_filter(u, loop.mirror))


@pytest.fixture(scope="module")
def linear():
    return LinearForecaster(5, orders=(16,), window=64).fit(signal(5, 8000), TS)


def every_controller(feedforward, linear):
    return [TraditionalPID(), PredictivePID("persistence", PersistenceForecaster(5)), PredictivePID("linear", linear),
            feedforward, PlainCommand()]


def mirror_l1(loop, n=2000):
    """``sum |g|`` of the mirror's impulse response: ``|G v| <= that x max |v|``."""
    imp = np.zeros((1, n))
    imp[0, 0] = 1.0
    from scipy.signal import lfilter

    from predictive_pointing.control.closed_loop import tf_coefficients

    b, a = tf_coefficients(loop.mirror)
    return float(np.sum(np.abs(lfilter(b, a, imp[0]))))


def fault_spec(kind):
    return F.FaultSpec(kind, 0.3, 0.0 if kind == "outlier" else 30.0, magnitude={"outlier": 5.0, "step": 2.0}.get(kind, 1.0),
                       rate=0.3 if kind in ("missing", "stale") else 1.0, seed=1)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("kind", F.KINDS)
def test_every_fault_kind_on_every_controller_is_finite_bounded_and_recovers(loop, feedforward, linear, kind, dtype):
    """With the actuator on (stroke 1.5 x P2V): no NaN / Inf, ``|r| <= max|d - c| + sum|g| x stroke / 2``;
    without it, every controller is back on its fault-free residual after the fault."""
    xy = signal(0, 5000).astype(dtype)
    fr = F.inject(xy, [fault_spec(kind)], TS)
    ctrls = every_controller(feedforward, linear)
    p2v = float(np.ptp(xy, axis=1).min())
    act = Actuator(stroke=1.5 * p2v, slew_per_ms=50.0, dac_bits=16)
    faulty = replace(loop, measured=fr.measured.astype(dtype), valid=fr.valid, detector=F.Detector(), actuator=act)
    sim = simulate_controllers(fr.truth.astype(dtype), faulty, ctrls)
    seen, _ = frames_seen(fr.truth, faulty)
    centre = seen.mean(axis=1, keepdims=True)
    bound = np.max(np.abs(fr.truth - centre), axis=1) + mirror_l1(loop) * act.stroke / 2
    for c, res in sim.results.items():
        r = res.residual(fr.truth)
        assert np.all(np.isfinite(r)) and np.all(np.isfinite(res.command)), c
        assert np.all(np.max(np.abs(r), axis=1) <= bound), (c, np.max(np.abs(r), axis=1), bound)
        assert np.all(np.abs(res.command - centre) <= act.stroke / 2 + 1e-9), c
    ideal = replace(faulty, actuator=None)
    clean = simulate_controllers(xy, loop, ctrls)
    sim = simulate_controllers(fr.truth, ideal, ctrls)
    for c, res in sim.results.items():
        diff = res.residual(fr.truth) - clean.results[c].residual(fr.truth if kind == "step" else xy)
        if kind == "step":  # the beam really stepped: compare with the same step, no faults in the sensor
            diff = res.residual(fr.truth) - simulate_controllers(fr.truth, loop, ctrls).results[c].residual(fr.truth)
        assert np.max(np.abs(diff[:, -1000:])) < 1e-6 * np.std(xy), (c, np.max(np.abs(diff[:, -1000:])))


def test_flagged_frames_are_never_seen_and_unflagged_ones_are_detected(loop):
    xy = signal(0, 5000)
    for kind in ("blackout", "stuck"):
        fr = F.inject(xy, [fault_spec(kind)], TS)
        seen, valid = frames_seen(fr.truth, replace(loop, measured=fr.measured, valid=fr.valid, detector=F.Detector()))
        _, a, b = fr.windows[0]
        assert not valid[:, a:b].any() and valid[:, :a].all() and valid[:, b:].all()
        np.testing.assert_array_equal(seen[:, a:b], np.broadcast_to(xy[:, a - 1:a], (2, b - a)))


def test_predictive_pid_bridges_with_its_own_forecast(loop, linear):
    """The first ``horizon`` frames of a gap are the forecast made before it; the rest hold the last of them."""
    xy = signal(0, 5000)
    fr = F.inject(xy, [F.FaultSpec("blackout", 0.3, 30.0)], TS)
    c = PredictivePID("linear", linear)
    seen, valid = frames_seen(fr.truth, replace(loop, measured=fr.measured, valid=fr.valid))
    bridged = c.bridged(seen, valid)
    _, a, b = fr.windows[0]
    np.testing.assert_allclose(bridged[:, a:a + 5], linear.predict(seen)[:, a:a + 5], atol=1e-12)
    np.testing.assert_array_equal(bridged[:, a + 5:b], np.broadcast_to(bridged[:, a + 4:a + 5], (2, b - a - 5)))
    np.testing.assert_array_equal(bridged[:, :a], seen[:, :a])
    np.testing.assert_array_equal(bridged[:, b:], seen[:, b:])


def test_bridging_beats_holding_on_dropped_frames(loop, linear):
    """Scattered dropped frames on a smooth signal: the linear forecast is closer than the held frame
    (the feedforward's is not on the twin: docs/faults.md)."""
    xy = signal(0, 5000)
    fr = F.inject(xy, [F.FaultSpec("missing", 0.3, 200.0, rate=0.5, seed=3)], TS)
    faulty = replace(loop, measured=fr.measured, valid=fr.valid)
    seen, valid = frames_seen(fr.truth, faulty)
    _, a, b = fr.windows[0]
    w = slice(a, b + int(0.1 / TS))
    for c in (PredictivePID("linear", linear),):
        bridged = simulate_controllers(fr.truth, faulty, [c]).results[c.name].residual(xy)
        held = c.run(seen, loop, {}).residual(xy)  # the same controller on the held frames
        rms = [float(np.sqrt(np.mean(r[:, w] ** 2))) for r in (bridged, held)]
        assert rms[0] < rms[1], (c.name, rms)


def test_feedforward_bridges_with_the_mirror_position_it_commanded(loop, feedforward):
    """The first ``L + 1`` frames of a gap are ``G_model FIR(held)`` there; the rest hold the last of them."""
    xy = signal(0, 5000)
    fr = F.inject(xy, [F.FaultSpec("missing", 0.3, 100.0, rate=0.4, seed=2), F.FaultSpec("blackout", 0.6, 10.0)], TS)
    seen, valid = frames_seen(fr.truth, replace(loop, measured=fr.measured, valid=fr.valid))
    bridged = feedforward.bridged(seen, valid, loop.mirror_model)
    m_model = mirror_filter(feedforward.fir.command(seen), loop.mirror_model)
    L = feedforward.fir.L
    _, a, b = fr.windows[1]
    run = np.zeros(valid.shape, int)  # position of each invalid frame in its gap
    for k in range(1, valid.shape[1]):
        run[:, k] = np.where(valid[:, k], 0, np.where(valid[:, k - 1], 1, run[:, k - 1] + 1))
    first = ~valid & (run <= L + 1)
    np.testing.assert_allclose(bridged[first], m_model[first], atol=1e-12)
    np.testing.assert_array_equal(bridged[:, a + L + 1:b], np.broadcast_to(bridged[:, a + L:a + L + 1], (2, b - a - L - 1)))
    np.testing.assert_array_equal(bridged[valid], seen[valid])


@pytest.mark.parametrize("k", [1300, 1500])
def test_bridging_stays_causal(loop, feedforward, linear, k):
    xy = signal(0, 3000)
    valid = np.ones(xy.shape, bool)
    valid[:, 1200:1350] = False  # a blackout before / around k
    faulty = replace(loop, valid=valid)
    for c in (PredictivePID("linear", linear), feedforward, TraditionalPID()):
        assert causality_violation(c, xy, faulty, k) == 0.0, c.name


def test_actuator_that_never_acts_changes_nothing(loop, feedforward, linear):
    xy = signal(0, 4000)
    ctrls = every_controller(feedforward, linear)
    a = simulate_controllers(xy, loop, ctrls)
    b = simulate_controllers(xy, replace(loop, actuator=Actuator(stroke=1e3, slew_per_ms=1e4, dac_bits=0)), ctrls)
    for c in a.results:
        np.testing.assert_allclose(b.results[c].mirror, a.results[c].mirror, atol=1e-12, rtol=0)


def test_the_actuator_downstream_goes_through_the_sensed_loop(loop):
    """Downstream, an actuator's loop is closed by control.downstream: limits that never bind give the plain
    sensed loop (the ResidualPID through the anti-windup servo equals its linear loop)."""
    from predictive_pointing.control.actuator import Actuator

    xy = signal(0, 3000)
    down = replace(loop, sensing="downstream")
    wide = replace(down, actuator=Actuator(stroke=1e6, slew_per_ms=None, dac_bits=0))
    assert wide.faulted
    plain = simulate_controllers(xy, down, [TraditionalPID()]).results["traditional"]
    limited = simulate_controllers(xy, wide, [TraditionalPID()]).results["traditional"]
    np.testing.assert_allclose(limited.command, plain.command, atol=1e-9, rtol=0)
    np.testing.assert_allclose(limited.mirror, plain.mirror, atol=1e-9, rtol=0)


# ---- the adaptive feedforward and the supervisor under faults --------------------------------------
from predictive_pointing.config import load_config  # noqa: E402
from predictive_pointing.control.adaptive import AdaptiveFeedforward  # noqa: E402
from predictive_pointing.control.supervisor import Supervisor  # noqa: E402


@pytest.fixture(scope="module")
def adaptive_ff(feedforward):
    return AdaptiveFeedforward.from_config(feedforward.fir, load_config())


def supervisor():
    return Supervisor("feedforward_adaptive", window_ms=50.0, ratio=1.2, dwell_ms=100.0, blend_ms=10.0, fallback_hold_ms=0.0)


@pytest.mark.parametrize("kind", F.KINDS)
def test_every_fault_kind_on_the_adaptive_feedforward_and_the_supervisor(loop, adaptive_ff, kind):
    xy = signal(0, 5000).astype(np.float32)
    fr = F.inject(xy, [fault_spec(kind)], TS)
    act = Actuator(stroke=1.5 * float(np.ptp(xy, axis=1).min()), slew_per_ms=1000.0, dac_bits=16)
    faulty = replace(loop, measured=fr.measured, valid=fr.valid, detector=F.Detector(), actuator=act)
    sim = simulate_controllers(fr.truth, faulty, [TraditionalPID(), adaptive_ff, supervisor()])
    seen, _ = frames_seen(fr.truth, faulty)
    centre = seen.mean(axis=1, keepdims=True)
    bound = np.max(np.abs(fr.truth - centre), axis=1) + mirror_l1(loop) * act.stroke / 2
    for c, res in sim.results.items():
        r = res.residual(fr.truth)
        assert np.all(np.isfinite(r)) and np.all(np.max(np.abs(r), axis=1) <= bound), c
        assert np.all(np.abs(res.command - centre) <= act.stroke / 2 + 1e-9), c


def test_every_result_says_where_a_limit_acted(loop, feedforward, linear, adaptive_ff):
    """With an actuator every controller's Result carries ``extra['saturated']`` (the supervisor reads
    its candidates'); the adaptive feedforward (fault-aware) drives the mirror with what it got through."""
    xy = signal(0, 5000)
    act = Actuator(stroke=1.2 * float(np.ptp(xy, axis=1).min()), slew_per_ms=1000.0, dac_bits=16)
    sim = simulate_controllers(xy, replace(loop, actuator=act), every_controller(feedforward, linear)
                               + [adaptive_ff, supervisor()])
    centre = xy.mean(axis=1, keepdims=True)
    for c, res in sim.results.items():
        assert res.extra["saturated"].shape == xy.shape, c
        assert np.all(np.abs(res.command - centre) <= act.stroke / 2 + 1e-9), c
    assert sim.results["feedforward_adaptive"].extra["saturated"].any()


def test_the_adaptive_feedforward_does_not_learn_from_invalid_frames(loop, adaptive_ff):
    """Garbage inside frames marked invalid changes the adaptation after them (almost) not at all;
    the same garbage in frames it trusts does."""
    xy = signal(0, 6000)
    valid = np.ones(xy.shape, bool)
    valid[:, 2000:2300] = False
    junk = xy.copy()
    junk[:, 2000:2300] += np.random.default_rng(0).normal(0, 3.0, size=(2, 300))
    after = slice(2300 + 400, None)
    change = {}
    for name, sig, v in (("clean", xy, valid), ("junk", junk, valid), ("trusted", junk, None)):
        change[name] = adaptive_ff.run(sig, replace(loop, valid=v), {}).extra["filter_change"][:, after]
    assert np.max(np.abs(change["junk"] - change["clean"])) < 1e-3 * np.max(np.abs(change["clean"]))
    assert np.max(np.abs(change["trusted"] - change["clean"])) > 1e-2 * np.max(np.abs(change["clean"]))


def test_the_supervisor_hands_the_mirror_to_the_pid_on_an_invalid_frame(loop, adaptive_ff):
    xy = signal(0, 8000)
    fr = F.inject(xy, [F.FaultSpec("blackout", 1.0, 5.0)], TS)
    faulty = replace(loop, measured=fr.measured, valid=fr.valid)
    sim = simulate_controllers(fr.truth, faulty, [TraditionalPID(), adaptive_ff, supervisor()])
    active = sim.results["supervised"].extra["active"]
    _, a, b = fr.windows[0]
    lag = int(np.ceil(loop.timing.delay_samples - 1e-9))
    assert np.all(active[:, a + lag:b + lag] == 0.0)  # on the PID from the first invalid frame it knows of
    assert np.all(active[:, :a + lag] == simulate_controllers(xy, loop, [TraditionalPID(), adaptive_ff, supervisor()])
                  .results["supervised"].extra["active"][:, :a + lag])  # causal: nothing changes before

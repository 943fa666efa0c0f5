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
                           not_config={"mirror_model", "noise", "residual_gains", "measured", "valid", "detector", "actuator"})


def test_result_refuses_an_extra_that_is_not_per_axis():
    """Extras are saved and plotted per axis: a (n,) array is refused where it is made, naming it."""
    u = np.zeros((2, 5))
    Result(command=u, mirror=u, extra={"ok": np.ones((2, 5))})
    with pytest.raises(ValueError, match=r"extra\['f_hz'\].*\(2, 5\).*\(5,\)"):
        Result(command=u, mirror=u, extra={"f_hz": np.ones(5)})

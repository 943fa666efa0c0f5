"""Shared cases of the sensed-loop tests (tests/control/test_downstream*.py): a variant sampling time and
mirror pair, a signal with a line that starts mid-series, nonlinear / time-varying / shadowing controllers."""

import numpy as np

from predictive_pointing.control.controllers import Controller, Feedforward, Loop, PredictivePID, Result, TraditionalPID
from predictive_pointing.control.feedforward import fit_feedforward, mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.forecast.oracle import OracleForecaster
from predictive_pointing.forecast.persistence import PersistenceForecaster

TS = 0.25e-3  # not the PHELIX Ts: a variant
MODEL = mirror_tf(230.0, 0.3, TS)  # not the paper's mirror either
OFF = mirror_tf(230.0 * 0.93, 0.3 * 1.08, TS)  # true mirror 7 % slower, 8 % more damped
TIMING = TimingModel(TS, delay_ms=0.55, model_latency_ms=0.3, horizon=5)  # delay 2.2 samples
GAINS = PIDGains(0.15, 0.08, 1e-4)


def signal(n, seed=0, offset=(40.0, -3.0)):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    xy = np.vstack([np.sin(2 * np.pi * 23 * t + 0.3) + 0.4 * np.sin(2 * np.pi * 71 * t),
                    np.cos(2 * np.pi * 41 * t)]) + 0.05 * rng.standard_normal((2, n))
    xy[:, n // 2:] += 0.3 * np.sin(2 * np.pi * 57 * t[n // 2:])  # a line that starts mid-series
    return xy + np.asarray(offset)[:, None]


class Saturating(Controller):
    """Nonlinear: PID on a tanh-compressed, delayed signal."""

    name = "saturating"
    lti = False

    def lag(self, loop):
        return 3

    def run(self, xy, loop, done=None):
        base = np.asarray(xy, float)[:, :1]
        ref = np.tanh(loop.timing.delayed(xy) - base) + base
        ref = np.concatenate([ref[:, :1], ref[:, :-1]], axis=1)  # one more sample late
        m, u = loop.servo.simulate(ref)
        return Result(command=u, mirror=m, reference=ref)


class Switching(Controller):
    """Time-varying: the feedforward's command, changed from a fixed sample on (causal, unlike n // 2)."""

    name = "switching"
    lti = False

    def __init__(self, fir, switch=70):
        self.fir, self.switch = fir, switch

    def lag(self, loop):
        return int(self.fir.L)

    def run(self, xy, loop, done=None):
        u = self.fir.command(xy)
        k = self.switch
        if xy.shape[1] > k:
            u[:, k:] = 0.5 * u[:, k:] + 0.5 * u[:, k - 1 : k]
        return Result(command=u, mirror=mirror_filter(u, loop.mirror))


class Shadowing(Controller):
    """Requires the traditional PID and averages its command with its own (a supervisor-like shape)."""

    name = "shadowing"
    lti = False
    requires = ("traditional",)

    def lag(self, loop):
        return 2

    def run(self, xy, loop, done=None):
        own = PredictivePID("p", PersistenceForecaster(5)).run(xy, loop).command
        u = 0.5 * (own + done["traditional"].command)
        return Result(command=u, mirror=mirror_filter(u, loop.mirror))


def make_fir():
    """The feedforward FIR both test files use (fitted on :func:`signal` with the model mirror)."""
    return fit_feedforward(signal(4000, seed=3), MODEL, TIMING.latency_samples, taps=8, ridge=1e-4)


def candidates(fir):
    return [TraditionalPID(), PredictivePID("persistence", PersistenceForecaster(5)),
            PredictivePID("oracle", OracleForecaster(5)), Feedforward(fir), Saturating(), Switching(fir), Shadowing()]


def loop(true=MODEL, sensing="downstream", noise=None, gains=GAINS, timing=TIMING):
    return Loop(TS, timing, true, gains, mirror_model=MODEL, sensing=sensing, noise=noise)

"""The per-sample supervisor equals the whole-segment one: powers, peaks, switches, guard trips, crossfades."""

import numpy as np
import pytest

from predictive_pointing.config import schema_default
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward, sliding_rms
from predictive_pointing.control.controllers import Loop, TraditionalPID
from predictive_pointing.control.supervisor import Supervisor, sliding_p2v
from predictive_pointing.control.supervisor_streaming import StreamingSupervisor, _MaxMin, _Window
import signal_classes as sc

TS = 0.244e-3


@pytest.fixture(scope="module")
def loop():
    return Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4))


def test_running_window_statistics_are_the_batch_ones():
    r = np.random.default_rng(0).normal(size=700) + 5.0
    w = _Window(50)
    np.testing.assert_array_equal([w.push(v) for v in r], sliding_rms(r, 50))
    m = _MaxMin(50)
    hl = np.array([m.push(v) for v in r])
    np.testing.assert_array_equal(hl[:, 0] - hl[:, 1], sliding_p2v(r, 50))


@pytest.fixture(scope="module")
def transient(loop):
    c = sc.make("transient", duration_s=2.0)
    fir = fit_feedforward(c.train, loop.mirror_model, loop.timing.latency_samples, taps=32)
    keys = ["enabled", "mode", "memory_ms", "block", "blend", "prior_samples", "anchor", "max_condition", "holdout",
            "trust", "crossfade"]
    s = AdaptSettings.from_config({k: schema_default(f"adaptive.feedforward.{k}") for k in keys})
    done = {"traditional": TraditionalPID().run(c.test, loop, {}),
            "feedforward_adaptive": AdaptiveFeedforward(fir, s, True).run(c.test, loop, {})}
    return c.test, done


@pytest.mark.parametrize("guard, peaks, hold", [(3.0, True, 0.0), (np.inf, False, 50.0), (10.0, True, 0.0)])
def test_equals_the_batch_supervisor(loop, transient, guard, peaks, hold):
    xy, done = transient
    sup = Supervisor("feedforward_adaptive", 50.0, 1.2, 100.0, 10.0, hold, guard=guard, peaks=peaks)
    res = sup.run(xy, loop, done)
    st = StreamingSupervisor.from_supervisor(sup, loop)
    up, ul = done["traditional"].command, done["feedforward_adaptive"].command
    got = np.stack([st.step(xy[:, k], up[:, k], ul[:, k]) for k in range(xy.shape[1])], axis=1)
    np.testing.assert_array_equal(got, res.command)  # the same arithmetic in the same order
    key = lambda e: (e[1], e[0])  # noqa: E731 - the batch lists events axis by axis
    want = sorted(zip(res.events["sample"], res.events["axis"], res.events["event"], res.events["to"]), key=key)
    have = sorted(((e["sample"], e["axis"], e["event"], e["to"]) for e in st.events), key=key)
    assert have == want
    assert any(e[3] == "feedforward_adaptive" for e in want)  # it did switch to the learned one
    if guard == 3.0:
        assert any(e[2] == "guard trip" for e in want)  # and the burst tripped the guard

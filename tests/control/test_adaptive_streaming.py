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

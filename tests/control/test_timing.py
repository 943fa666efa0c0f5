"""Timing model: sample counts, the no-future rule, exact fractional delay, predictive reference."""

import numpy as np
import pytest

from predictive_pointing.control.timing import TimingModel
from predictive_pointing.errors import ConfigError, TimingError

from schema_defaults import assert_schema_defaults  # noqa: E402 (tests/helpers)

TS = 0.244e-3


def test_paper_numbers():
    tm = TimingModel(TS)
    assert tm.delay_samples == pytest.approx(0.6 / 0.244)
    assert tm.total_latency_samples == pytest.approx(0.9 / 0.244)
    assert tm.latency_samples == 4
    assert tm.paper_rule_ok
    assert tm.check() is tm


def test_refuses_a_config_that_sees_the_future():
    with pytest.raises(TimingError, match=r"model\.horizon=3 .*control\.delay_ms=0\.6.*3\.689"):
        TimingModel(TS, horizon=3).check()
    with pytest.raises(TimingError):
        TimingModel(TS, horizon=5, lead=2).check()
    TimingModel(TS, horizon=5, lead=1).check()  # 4 samples >= 3.69
    four = TimingModel(TS, horizon=4).check()  # causal, though not the paper's stricter rule
    assert not four.paper_rule_ok
    assert issubclass(TimingError, ConfigError)


@pytest.mark.parametrize("kw", [{"ts": 0}, {"ts": TS, "delay_ms": -1}, {"ts": TS, "horizon": 0}, {"ts": TS, "lead": 0.5}])
def test_bad_values(kw):
    with pytest.raises(ConfigError):
        TimingModel(**kw)


def test_delay_exact_on_ramp():
    tm = TimingModel(TS)
    k = np.arange(100.0)
    d = 3.0 + 2.0 * k
    ref = tm.delayed(d)
    D = tm.delay_samples
    np.testing.assert_allclose(ref[3:], 3.0 + 2.0 * (k[3:] - D), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ref[:3], 3.0)  # before the first sample: hold d[0]


def test_delay_on_low_frequency_sine_and_shapes():
    tm = TimingModel(TS)
    t = np.arange(20000) * TS
    f = 5.0
    xy = np.vstack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    ref = tm.delayed(xy)
    assert ref.shape == xy.shape and np.all(np.isfinite(ref))
    exact = np.vstack([np.sin(2 * np.pi * f * (t - 0.6e-3)), np.cos(2 * np.pi * f * (t - 0.6e-3))])
    bound = (2 * np.pi * f * TS) ** 2 / 8  # linear-interpolation error bound for a unit sine
    assert np.max(np.abs(ref[:, 3:] - exact[:, 3:])) <= bound
    assert tm.delayed(np.ones(5)).tolist() == [1.0] * 5


def test_integer_delay_is_a_plain_shift():
    tm = TimingModel(1e-3, delay_ms=2.0, model_latency_ms=0.0, horizon=2)
    d = np.random.default_rng(0).normal(size=50)
    ref = tm.delayed(d)
    np.testing.assert_allclose(ref[2:], d[:-2], atol=1e-15)


def test_predictive_reference_shift():
    f = np.vstack([np.arange(10.0), 10 + np.arange(10.0)])
    f[:, :2] = np.nan
    tm0 = TimingModel(TS, horizon=6)
    np.testing.assert_array_equal(tm0.predictive_reference(f), f)
    tm2 = TimingModel(TS, horizon=8, lead=2)
    r = tm2.predictive_reference(f)
    np.testing.assert_array_equal(r[0, :8], np.arange(2.0, 10.0))
    np.testing.assert_array_equal(r[0, 8:], [9.0, 9.0])  # tail held
    assert np.all(np.isfinite(r))


def test_dict_roundtrip():
    tm = TimingModel(TS, 0.5, 0.2, 6, 1)
    back = TimingModel.from_dict(tm.to_dict())
    assert back == tm and tm.to_dict()["latency_samples"] == 3


def test_defaults_are_the_schemas():
    assert_schema_defaults(TimingModel, {"delay_ms": "control.delay_ms", "model_latency_ms": "control.model_latency_ms",
                                         "horizon": "model.horizon", "lead": "control.lead"})

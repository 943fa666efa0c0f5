"""Controllers built from the config and the tuned artefacts."""

import numpy as np
import pytest

from predictive_pointing.config import load_config
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf
from predictive_pointing.control.controllers import Feedforward, Loop, PredictivePID, TraditionalPID
from predictive_pointing.control.registry import Artefacts, FACTORIES, build_controllers, load_loop, register
from predictive_pointing.errors import ConfigError, DataError
from predictive_pointing.io import write_json

TS = 0.244e-3


@pytest.fixture()
def control_dir(tmp_path):
    timing = TimingModel(TS)
    write_json(tmp_path / "pid.json", {"kp": 0.5, "ki": 0.1, "kd": 1e-4, "timing": timing.to_dict(),
                                       "mirror": {"f_hz": 200.0, "zeta": 0.35}})
    rng = np.random.default_rng(0)
    xy = np.cumsum(rng.normal(size=(2, 3000)), axis=1) * 0.01
    fit_feedforward(xy, mirror_tf(200.0, 0.35, TS), timing.latency_samples, taps=8).save(tmp_path / "feedforward.npz")
    return tmp_path


def test_load_loop_reads_the_tuned_gains_and_checks_ts(control_dir):
    loop = load_loop(control_dir, TS, load_config({}))
    assert loop.gains == PIDGains(0.5, 0.1, 1e-4) and loop.timing.horizon == 5
    with pytest.raises(ConfigError, match="ts="):
        load_loop(control_dir, 2 * TS)
    with pytest.raises(ConfigError, match="horizon"):
        load_loop(control_dir, TS, load_config({"model": {"horizon": 7}}))
    with pytest.raises(DataError, match="tune"):
        load_loop(control_dir / "nowhere", TS)


def test_load_loop_mirror_is_coefficients_equal_to_python_controls(control_dir):
    """The simulation's mirror needs no python-control: a DiscreteTF with mirror_tf's coefficients."""
    from predictive_pointing.control.closed_loop import DiscreteTF, tf_coefficients

    loop = load_loop(control_dir, TS)
    assert isinstance(loop.mirror, DiscreteTF) and loop.mirror.dt == TS
    for x, y in zip(tf_coefficients(loop.mirror), tf_coefficients(mirror_tf(200.0, 0.35, TS))):
        assert x.tobytes() == y.tobytes()


def test_build_controllers_in_order(control_dir):
    cfg = load_config({})
    loop = load_loop(control_dir, TS, cfg)
    f = np.zeros((2, 100))
    art = Artefacts(control_dir=control_dir, forecasts={"linear": f, "oracle": f}, warmup=10)
    ctrls = build_controllers({**cfg, "controllers": ["feedforward"]}, art, loop)
    assert [c.name for c in ctrls] == ["traditional", "linear", "oracle", "feedforward"]
    assert isinstance(ctrls[0], TraditionalPID) and isinstance(ctrls[1], PredictivePID) and ctrls[1].warmup == 10
    assert isinstance(ctrls[3], Feedforward) and ctrls[3].fir.taps == 8
    with pytest.raises(ConfigError, match="unknown controller 'nope'"):
        build_controllers({**cfg, "controllers": ["nope"]}, art, loop)


def test_register_adds_a_factory_and_lags_are_checked(control_dir):
    cfg = load_config({})
    loop = load_loop(control_dir, TS, cfg)

    class Early(TraditionalPID):
        name = "early"

    try:
        register("early")(lambda cfg, art, loop: Early())
        with pytest.raises(ConfigError, match="'early'"):  # lag 2 < latency 4: a learned controller may not
            build_controllers({**cfg, "controllers": ["early"]}, Artefacts(control_dir=control_dir), loop)
    finally:
        FACTORIES.pop("early", None)

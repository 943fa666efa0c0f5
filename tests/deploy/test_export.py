"""Export: one bundle per configured controller, parameters in standard forms, the rest skipped with a reason."""

import json

import numpy as np
import pytest

from predictive_pointing.deploy.export import export_bundles
from tiny_bundle import CONTROLLERS, build


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    return build(tmp_path_factory.getbasetemp() / "deploy")


def _m(res, c):
    return json.loads((res / "export" / c / "manifest.json").read_text())


def test_kinds_and_forms(tiny):
    cfg, res = tiny
    info = json.loads((res / "control" / "pid.json").read_text())
    trad = _m(res, "traditional")
    assert trad["kind"] == "pid" and trad["reference"]["type"] == "delayed"
    b = trad["pid"]["difference_equation"]["b"]
    kd_n = info["kd"] / trad["sample_period_s"]
    assert b == pytest.approx([info["kp"] + info["ki"] + kd_n, -info["kp"] - 2 * kd_n, kd_n])
    assert trad["pid"]["difference_equation"]["a"] == [1.0, -1.0, 0.0]
    assert trad["reference"]["delay_samples"] == pytest.approx(0.6e-3 / trad["sample_period_s"])
    lin = _m(res, "linear")
    assert lin["kind"] == "predictive_pid" and lin["predictor"]["type"] == "linear"
    assert np.shape(lin["predictor"]["coef"]) == (1 + 2 * lin["predictor"]["order"], 2)
    # the predictive PIDs switch at the forecasts' shared warm-up (the Patch-MLP's N - 1 + horizon)
    assert lin["reference"]["switch_sample"] == cfg["model"]["window"] - 1 + cfg["model"]["horizon"]
    assert lin["reference"]["forecast_age"] == cfg["model"]["horizon"] - cfg["control"]["lead"]
    ff = _m(res, "feedforward")
    assert ff["kind"] == "feedforward" and "pid" not in ff
    assert np.shape(ff["fir"]["taps"]) == (2, cfg["control"]["feedforward"]["taps"])
    assert ff["fir"]["dead_time_samples"] == ff["timing"]["latency_samples"]
    lq = _m(res, "lqg")
    assert lq["kind"] == "lqg" and lq["lqg"]["dead_time_samples"] == lq["timing"]["latency_samples"]
    assert all(np.shape(ax["sos"])[1] == 6 and ax["max_pole_radius"] < 1 for ax in lq["lqg"]["axes"])
    nf = _m(res, "feedforward_neural")
    assert nf["kind"] == "neural_feedforward" and nf["predictor"]["horizon"] == nf["fir"]["dead_time_samples"]
    assert set(nf["files"]) == {"feedforward_neural.onnx", "feedforward_neural_weights.npz"}
    assert nf["predictor"]["onnx_check"]["max_rel_normwise"] < 1e-5
    pm = _m(res, "patchmlp")
    assert set(pm["files"]) == {"patchmlp.onnx", "patchmlp_weights.npz"}
    assert pm["predictor"]["onnx_check"]["max_rel_normwise"] < 1e-5
    assert pm["provenance"]["config"]["model"]["window"] == cfg["model"]["window"]
    assert pm["provenance"]["sources"]["models/patchmlp.pt"]
    assert pm["provenance"]["training_segment"]["segment_id"] == "seg000"
    assert len(pm["provenance"]["training_segment"]["sha256"]) == 64


def test_state_space_is_the_servo_filter(tiny):
    from scipy.signal import lfilter, ss2tf

    _, res = tiny
    s = _m(res, "traditional")["servo"]
    ss = s["state_space_ref_to_command"]
    b, a = ss2tf(np.array(ss["A"]), np.array(ss["B"]), np.array(ss["C"]), np.array(ss["D"]))
    f = s["ref_to_command"]
    x = np.random.default_rng(0).normal(size=500)
    np.testing.assert_allclose(lfilter(b[0], a, x), lfilter(f["b"], f["a"], x), atol=1e-9)


def test_unexportable_controllers_are_listed(tiny, tmp_path):
    cfg, res = tiny
    out = export_bundles({**cfg, "controllers": ["feedforward", "lqg_adaptive"]}, res, tmp_path / "e",
                         controllers=["traditional", "lqg_adaptive"], check_windows=10)
    assert list(out["bundles"]) == ["traditional"]
    assert "lqg_adaptive" in out["skipped"] and out["skipped"]["lqg_adaptive"]
    assert sorted(p.name for p in (tmp_path / "e").iterdir()) == ["traditional"]
    assert set(CONTROLLERS) <= {p.name for p in (res / "export").iterdir()}


def test_linear_adaptive_and_the_simulated_plant(tiny, tmp_path):
    """linear_adaptive: the linear predictor, its adaptation settings as the batch runs them; every bundle
    records the simulated plant (sensing, mirror error, noise, actuator); the feedforward its model mirror."""
    from predictive_pointing.config import load_config
    from tiny_bundle import CFG

    _, res = tiny
    cfg = load_config({**CFG, "controllers": ["linear_adaptive"], "adaptive": {"linear": {"max_order": 3}}})
    export_bundles(cfg, res, tmp_path / "e", controllers=["linear_adaptive"], check_windows=10)
    m = json.loads((tmp_path / "e" / "linear_adaptive" / "manifest.json").read_text())
    a = m["adaptive"]["linear"]
    assert m["kind"] == "linear_adaptive" and m["predictor"]["type"] == "linear"
    assert a["max_order"] == 3 and a["objective"] == cfg["adaptive"]["linear"]["objective"]
    assert a["update_lag"] == m["predictor"]["horizon"] == m["reference"]["forecast_age"]
    assert a["invalid_span"] == m["predictor"]["order"] - 1 + m["predictor"]["horizon"] + 128
    assert m["servo"]["ref_to_mirror"]["b"] and m["schema_version"] == "1.2" and "actuator" not in m
    assert m["simulation"]["actuator"]["enabled"] is False and m["simulation"]["sensing"] == "upstream"
    assert m["simulation"]["actuator"]["stroke"] == cfg["actuator"]["stroke"]
    assert _m(res, "feedforward")["fir"]["mirror_model"]["a"][0] == 1.0


@pytest.mark.parametrize("change,match", [({"control": {"mirror_error": {"f_pct": 5.0}}}, "mirror_error"),
                                          ({"control": {"sensing": "downstream"}}, "sensing")])
def test_refuses_what_a_bundle_cannot_reproduce(tiny, tmp_path, change, match):
    from predictive_pointing.config import load_config
    from predictive_pointing.errors import ConfigError
    from tiny_bundle import CFG

    _, res = tiny
    cfg = load_config({**CFG, **change})
    with pytest.raises(ConfigError, match=match):
        export_bundles(cfg, res, tmp_path / "e", controllers=["traditional"], check_windows=10)
    assert not (tmp_path / "e").exists()


def test_supervisor_with_another_learned_candidate_is_skipped(tiny, tmp_path):
    from predictive_pointing.config import load_config
    from tiny_bundle import CFG

    _, res = tiny
    cfg = load_config({**CFG, "controllers": ["feedforward", "supervised"], "supervisor": {"learned": "feedforward"}})
    out = export_bundles(cfg, res, tmp_path / "e", controllers=["supervised"], check_windows=10)
    assert out["bundles"] == {} and "feedforward_adaptive" in out["skipped"]["supervised"]


def test_supervisor_settings_reach_the_bundle_and_the_runtime(tiny, tmp_path):
    """Non-default saturation and fault-return settings travel in the manifest; the runtime's supervisor uses them."""
    from predictive_pointing.config import load_config
    from predictive_pointing.deploy.manifest import validate_manifest
    from predictive_pointing.deploy.runtime import load_controller
    from tiny_bundle import CFG

    _, res = tiny
    cfg = load_config({**CFG, "controllers": ["feedforward_adaptive", "supervised"],
                       "supervisor": {"saturation_ms": 5.0, "saturation_window_ms": 20.0, "fault_hold_ms": 30.0}})
    export_bundles(cfg, res, tmp_path / "e", controllers=["supervised"], check_windows=10)
    m = json.loads((tmp_path / "e" / "supervised" / "manifest.json").read_text())
    validate_manifest(m)
    ms = m["sample_period_s"] * 1e3
    s = m["adaptive"]["supervisor"]
    assert (s["saturation_allowed"], s["saturation_window"], s["fault_hold"]) == (
        round(5.0 / ms), round(20.0 / ms), round(30.0 / ms))
    sup = load_controller(tmp_path / "e" / "supervised").sup
    assert (sup.sat_allowed, sup.sat_window, sup.fault_hold) == (s["saturation_allowed"], s["saturation_window"],
                                                                 s["fault_hold"])


def test_actuator_limits_reach_the_manifest(tiny, tmp_path):
    """actuator.enabled: the limits in the axes' units as the config states them, the centre (start: the first frame;
    mean: fixed at the training segment's mean), lqg's mirror loop; schema 1.2; the ideal bundles carry none."""
    from predictive_pointing.config import load_config
    from predictive_pointing.deploy.manifest import validate_manifest
    from predictive_pointing.errors import CheckpointError
    from tiny_bundle import CFG

    _, res = tiny
    act = {"enabled": True, "stroke": 3.0, "slew_per_ms": None, "dac_bits": 0, "anti_windup": False}
    for centre in ("start", "mean"):
        cfg = load_config({**CFG, "actuator": {**act, "centre": centre}})
        export_bundles(cfg, res, tmp_path / centre, controllers=["traditional", "lqg"], check_windows=10)
        m = json.loads((tmp_path / centre / "traditional" / "manifest.json").read_text())
        a = m["actuator"]
        assert (a["stroke"], a["slew_per_ms"], a["dac_bits"], a["anti_windup"]) == (3.0, None, 0, False)
        assert a["saturation_feedback"] is True and a["unit"] == "px" and m["schema_version"] == "1.2"
        assert a["centre"]["mode"] == {"start": "start", "mean": "fixed"}[centre] and a["centre"]["config"] == centre
        if centre == "mean":
            assert len(a["centre"]["value"]) == 2 and abs(a["centre"]["value"][0] - 300.0) < 1.0  # the beam's x
        lq = json.loads((tmp_path / centre / "lqg" / "manifest.json").read_text())
        assert all(set(ax["mirror_loop"]) >= {"Km", "Acl", "Bm"} for ax in lq["lqg"]["axes"])
    assert "actuator" not in _m(res, "traditional")
    bad = dict(m, actuator={**m["actuator"], "centre": {"mode": "fixed"}})
    with pytest.raises(CheckpointError, match="actuator.centre"):
        validate_manifest(bad)  # a fixed centre needs its value
    with pytest.raises(CheckpointError, match="actuator.stroke"):
        validate_manifest(dict(m, actuator={**m["actuator"], "stroke": -1.0}))

"""Replay of a recorded segment through a running service: parity with the simulation, no frame lost."""

import numpy as np
import pytest

from predictive_pointing.deploy.replay import replay, round_trip, simulated_commands
from predictive_pointing.errors import ConfigError
from tiny_bundle import TS, build


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    return build(tmp_path_factory.getbasetemp() / "deploy")


@pytest.mark.parametrize("name,tol", [("traditional", 1e-9), ("linear", 1e-9), ("feedforward", 1e-9), ("lqg", 1e-9),
                                      ("patchmlp", 1e-5),
                                      ("feedforward_neural", 1e-5)])
def test_replay_parity(tiny, name, tol):
    cfg, res = tiny
    xy, ts, want = simulated_commands(cfg, res, "seg001", name)
    assert ts == TS
    rep = round_trip(res / "export" / name, xy, ts, want, pace="ts" if name == "traditional" else "asap")
    assert rep["exit_status"] == 0
    assert rep["frames_sent"] == xy.shape[1] == rep["service"]["frames"]
    assert rep["replies_out_of_order"] == 0 and rep["skipped_reported"] == 0 and rep["service"]["skipped"] == 0
    if tol == 1e-9:
        assert rep["max_abs_diff"] <= tol
    else:
        assert rep["max_rel_diff"] <= tol
    assert np.isfinite(rep["rtt_p99_s"]) and rep["rtt_p50_s"] <= rep["rtt_p99_s"] <= rep["rtt_p999_s"]


def test_bad_pace():
    with pytest.raises(ConfigError, match="pace"):
        replay("tcp://127.0.0.1:1", np.zeros((2, 3)), TS, pace="fast")


@pytest.mark.parametrize("name", ["linear", "feedforward"])
def test_replay_invalid_frames(tiny, name):
    """Frames flagged invalid (garbage in them) and a NaN axis through the service: the faulted simulation's
    commands (held frame per axis, the bridges), nothing lost."""
    from predictive_pointing.deploy.replay import simulate_signal

    cfg, res = tiny
    xy, ts, _ = simulated_commands(cfg, res, "seg001", name)
    flag = np.ones(xy.shape[1], dtype=bool)
    flag[700:705] = False
    flag[1200:1230] = False
    sent = xy.copy()
    sent[:, ~flag] = 1e6  # what an invalid frame may carry
    sent[1, 1500:1503] = np.nan  # one axis missing: that axis only
    valid = np.vstack([flag, flag]) & np.isfinite(sent)
    want = simulate_signal(cfg, res, sent, ts, name, valid=valid)
    rep = round_trip(res / "export" / name, sent, ts, want, pace="asap", valid=flag)
    assert rep["exit_status"] == 0 and rep["replies_out_of_order"] == 0
    assert rep["service"]["held"] == 5 + 30 + 3
    assert rep["max_abs_diff"] <= 1e-9


def test_the_replay_stage_takes_the_bundles_actuator_centre(monkeypatch, tmp_path):
    """With --bundle, the expected commands use the stroke centre the bundle states (a fixed one, from
    actuator.centre: mean at export); without, the simulation's own (None)."""
    import json

    from predictive_pointing.deploy import replay as rp
    from predictive_pointing.stages import replay as stage

    seen = []

    def fake_sim(cfg, results, segment, controller, actuator_centre=None):
        seen.append(actuator_centre)
        return np.zeros((2, 4)), TS, np.zeros((2, 4))

    monkeypatch.setattr(rp, "simulated_commands", fake_sim)
    monkeypatch.setattr(rp, "replay", lambda *a, **k: {"commands": None, "status": None})
    monkeypatch.setattr(rp, "bundle_centre", lambda b: [1.5, -2.0] if b == "fixed_bundle" else None)
    stage.main({}, tmp_path, "seg001", "traditional", "tcp://127.0.0.1:1", bundle="fixed_bundle")
    stage.main({}, tmp_path, "seg001", "traditional", "tcp://127.0.0.1:1")
    assert seen == [[1.5, -2.0], None]
    out = tmp_path / "r.json"
    stage.main({}, tmp_path, "seg001", "traditional", "tcp://127.0.0.1:1", out=out)
    assert json.loads(out.read_text())["controller"] == "traditional"

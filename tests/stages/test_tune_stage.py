"""Stage tune on a tiny dataset: pid.json, feedforward.npz, sensitivity table; timing refused."""

import json

import numpy as np
import pandas as pd
import pytest

from predictive_pointing import cli
from predictive_pointing.control.feedforward import FeedforwardFIR
from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.errors import ConfigError, TimingError
from predictive_pointing.stages import tune

TS = 0.244e-3


def make_dataset(folder, n=8000, seeds=(0, 1)):
    rows = []
    for i, seed in enumerate(seeds):
        rng = np.random.default_rng(seed)
        t = np.arange(n) * TS
        xy = np.vstack([200 + 2 * np.sin(2 * np.pi * 19 * t + seed), 50 + 1.5 * np.sin(2 * np.pi * 37 * t)])
        xy += 0.05 * rng.normal(size=xy.shape)
        seg = Segment(f"s{i:03d}", xy, TS, f"2024-01-01T10:{5 * i:02d}:00", role="train" if i == 0 else "test",
                      source="synthetic", units="px")
        rows.append(seg.index_row(write_segment(folder, seg)))
    return write_index(folder, rows)


def cfg(tune_pid=False, horizon=5, **control):
    c = {"model": {"horizon": horizon},
         "control": {"pid": {"tune": tune_pid, "kp": 0.3, "ki": 0.5, "kd": 5e-4}, "feedforward": {"taps": 16}}}
    c["control"].update(control)
    return c


def test_fixed_gains(tmp_path):
    index = make_dataset(tmp_path / "data")
    out = tune.main(cfg(), index, tmp_path / "control")
    info = json.loads(out["pid"].read_text())
    assert (info["kp"], info["ki"], info["kd"], info["tuned"]) == (0.3, 0.5, 5e-4, False)
    assert info["timing"]["latency_samples"] == 4 and info["timing"]["ts"] == pytest.approx(TS)
    assert info["margins"]["gain_margin"] > 1 and info["margins"]["phase_margin_deg"] > 0
    assert len(info["train_rms"]) == 2 and info["mirror"] == {"f_hz": 200.0, "zeta": 0.35}
    ff = FeedforwardFIR.load(out["feedforward"])
    assert ff.h.shape == (2, 16) and ff.L == 4
    sens = pd.read_csv(out["sensitivity"])
    assert len(sens) == 1 + 3 * 4 and sens.loc[0, "rms_ratio_x"] == 1.0
    assert set(sens["f_error_pct"]) == {0, -10, -5, 5, 10}


def test_tuned(tmp_path):
    index = make_dataset(tmp_path / "data", n=6000)
    out = tune.main(cfg(tune_pid=True), index, tmp_path / "control")
    info = json.loads(out["pid"].read_text())
    assert info["tuned"] and info["margins"]["stable"]
    assert max(info["train_rms"]) < 0.5 * min(info["raw_rms"])


def test_timing_refused_and_cli(tmp_path, capsys):
    index = make_dataset(tmp_path / "data", n=3000)
    with pytest.raises(TimingError):
        tune.main(cfg(horizon=3), index, tmp_path / "control")
    assert not (tmp_path / "control" / "pid.json").exists()
    with pytest.raises(ConfigError, match="model-latency-ms"):
        tune.main(cfg(use_measured_latency=True), index, tmp_path / "control")
    rc = cli.main(["tune", "--config", json.dumps(cfg(horizon=3)), "--index", str(index),
                   "--out-dir", str(tmp_path / "control")])
    assert rc == 2 and "model.horizon=3" in capsys.readouterr().err
    rc = cli.main(["tune", "--config", json.dumps(cfg(use_measured_latency=True)), "--index", str(index),
                   "--out-dir", str(tmp_path / "c2"), "--model-latency-ms", "0.2"])
    assert rc == 0
    assert json.loads((tmp_path / "c2" / "pid.json").read_text())["timing"]["model_latency_ms"] == 0.2


def test_help():
    with pytest.raises(SystemExit) as exc:
        cli.main(["tune", "--help"])
    assert exc.value.code == 0


def test_both_sensings_and_noise_floor_in_pid_json(tmp_path):
    index = make_dataset(tmp_path / "data", n=6000)
    out = tune.main(cfg(tune_pid=True, sensing="downstream", pid={"tune": True, "kp": 0.3, "ki": 0.5, "kd": 5e-4,
                                                                 "starts": 2, "maxiter": 80}),
                    index, tmp_path / "control")
    info = json.loads(out["pid"].read_text())
    assert info["sensing"] == "downstream" and set(info["by_sensing"]) == {"upstream", "downstream"}
    down = info["by_sensing"]["downstream"]
    assert (info["kp"], info["ki"], info["kd"]) == (down["kp"], down["ki"], down["kd"])
    assert down["margins"]["loop"].startswith("C D G") and down["margins"]["delay_margin_s"] > 0
    assert info["by_sensing"]["upstream"]["margins"]["loop"] == "C G"
    assert len(info["noise_floor"]) == 2 and 0.02 < info["noise_floor"][0] < 0.1  # the data's 0.05 white noise


def test_fixed_gains_unstable_downstream_are_refused(tmp_path):
    index = make_dataset(tmp_path / "data", n=3000)
    hot = {"tune": False, "kp": 0.5, "ki": 0.2, "kd": 0.0}
    info = json.loads(tune.main(cfg(pid=hot), index, tmp_path / "c1")["pid"].read_text())
    assert info["stable"] and info["by_sensing"]["downstream"]["stable"] is False
    with pytest.raises(ConfigError, match="delay inside the loop"):
        tune.main(cfg(pid=hot, sensing="downstream"), index, tmp_path / "c2")
    assert not (tmp_path / "c2" / "pid.json").exists()


def test_sensitivity_as_its_own_job_equals_the_one_written_with_the_rest(tmp_path):
    index = make_dataset(tmp_path / "data")
    together = tune.main(cfg(), index, tmp_path / "together")
    base = ["tune", "--config", json.dumps(cfg()), "--index", str(index), "--out-dir", str(tmp_path / "apart")]
    assert cli.main(base + ["--sensitivity", "no"]) == 0
    assert not (tmp_path / "apart" / "feedforward_sensitivity.csv").exists()
    assert (tmp_path / "apart" / "pid.json").read_bytes() != b""
    assert cli.main(base + ["--sensitivity", "only"]) == 0
    assert (tmp_path / "apart" / "feedforward_sensitivity.csv").read_bytes() == together["sensitivity"].read_bytes()


def test_sensitivity_only_needs_the_tuned_pid_json(tmp_path, capsys):
    index = make_dataset(tmp_path / "data", n=3000)
    rc = cli.main(["tune", "--config", json.dumps(cfg()), "--index", str(index), "--out-dir", str(tmp_path / "c"),
                   "--sensitivity", "only"])
    assert rc != 0 and "pid.json" in capsys.readouterr().err

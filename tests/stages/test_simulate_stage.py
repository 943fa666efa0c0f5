"""Stage simulate on a tiny dataset: every controller, the oracle beats the traditional PID."""

import json

import numpy as np
import pandas as pd
import pytest

from predictive_pointing import cli
from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.errors import ConfigError, DataError
from predictive_pointing.stages import simulate, tune

TS = 0.244e-3
N = 8000
WARMUP = 300
H = 5


def series(seed):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * TS
    xy = np.vstack([200 + 2 * np.sin(2 * np.pi * 19 * t + seed) + np.sin(2 * np.pi * 61 * t),
                    50 + 1.5 * np.sin(2 * np.pi * 37 * t + 0.5 * seed)])
    return xy + 0.02 * rng.normal(size=xy.shape)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim")
    rows = []
    for i in range(2):
        seg = Segment(f"s{i:03d}", series(i), TS, f"2024-01-01T10:{30 * i:02d}:00",
                      role="train" if i == 0 else "test", source="synthetic", units="px")
        rows.append(seg.index_row(write_segment(root / "data", seg)))
    index = write_index(root / "data", rows)
    cfg = {"model": {"horizon": H}, "controllers": ["feedforward"],
           "control": {"pid": {"tune": False, "kp": 0.3, "ki": 0.5, "kd": 5e-4}, "feedforward": {"taps": 16}}}
    tune.main(cfg, index, root / "control")
    xy = series(1)
    oracle = xy.astype(np.float32)
    persistence = np.full_like(xy, np.nan)
    persistence[:, H:] = xy[:, :-H]  # forecast of d[k] from the window ending at k - H
    oracle[:, :WARMUP] = np.nan
    persistence[:, :WARMUP] = np.nan
    fc = root / "forecasts" / "s001.npz"
    fc.parent.mkdir()
    np.savez(fc, persistence=persistence.astype(np.float32), oracle=oracle, warmup=np.int64(WARMUP))
    return root, index, cfg, fc


def run_sim(dataset, out_name="s001.npz"):
    root, index, cfg, fc = dataset
    return simulate.main(cfg, index, fc, root / "control", "s001", root / "simulate" / out_name)


def test_outputs_and_known_ordering(dataset):
    out = run_sim(dataset)
    with np.load(out["npz"]) as z:
        names = list(z["controllers"])
        assert names == ["traditional", "persistence", "oracle", "feedforward"]
        valid = int(z["valid_from"])
        assert valid > WARMUP and float(z["ts"]) == pytest.approx(TS)
        raw = z["raw"].astype(float)
        assert raw.shape == (2, N) and z["raw"].dtype == np.float32
        for c in names:
            assert z[f"residual_{c}"].shape == (2, N) and z[f"residual_{c}"].dtype == np.float32
            assert np.all(np.isfinite(z[f"residual_{c}"]))
            assert f"mirror_{c}" not in z.files and f"ref_{c}" not in z.files  # derivable, not stored
        rms = {c: np.std(z[f"residual_{c}"][:, valid:].astype(float), axis=1) for c in names}
        # warm-up: the predictive controllers follow the traditional reference
        np.testing.assert_allclose(z["residual_oracle"][:, :WARMUP], z["residual_traditional"][:, :WARMUP])
    assert np.all(rms["oracle"] < 0.7 * rms["traditional"])
    assert np.all(rms["feedforward"] < rms["traditional"])
    assert np.all(rms["traditional"] < 0.5 * np.std(raw[:, valid:], axis=1))
    metrics = pytest.importorskip("predictive_pointing.metrics")
    rows = pd.read_csv(out["csv"])
    assert list(rows.columns) == metrics.SEGMENT_COLUMNS
    assert len(rows) == 4 * 2
    assert rows["hours"].unique().tolist() == [0.5]
    g = rows.set_index(["controller", "axis"])["g_rms"]
    assert g["oracle", "x"] < g["traditional", "x"] and g["oracle", "y"] < g["traditional", "y"]


def test_same_as_library_call(dataset):
    """The stage's traditional residual equals a direct ServoLoop simulation."""
    from predictive_pointing.control import PIDGains, ServoLoop, TimingModel, mirror_tf, pid_tf

    out = run_sim(dataset, "again.npz")
    xy = series(1)
    loop = ServoLoop(mirror_tf(200.0, 0.35, TS), pid_tf(PIDGains(0.3, 0.5, 5e-4), TS))
    m, _ = loop.simulate(TimingModel(TS).delayed(xy))
    with np.load(out["npz"]) as z:
        np.testing.assert_allclose(z["residual_traditional"], (xy - m).astype(np.float32), atol=1e-4)


def test_errors(dataset, tmp_path):
    root, index, cfg, fc = dataset
    with pytest.raises(DataError, match="no segment"):
        simulate.main(cfg, index, fc, root / "control", "nope", tmp_path / "x.npz")
    with pytest.raises(DataError, match="pid.json"):
        simulate.main(cfg, index, fc, tmp_path, "s001", tmp_path / "x.npz")
    with pytest.raises(ConfigError, match="horizon"):
        simulate.main({**cfg, "model": {"horizon": 6}}, index, fc, root / "control", "s001", tmp_path / "x.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, oracle=np.zeros((2, 10), np.float32), warmup=np.int64(0))
    with pytest.raises(DataError, match="shape"):
        simulate.main(cfg, index, bad, root / "control", "s001", tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


def test_cli(dataset):
    root, index, cfg, fc = dataset
    out = root / "simulate" / "cli.npz"
    rc = cli.main(["simulate", "--config", json.dumps(cfg), "--index", str(index), "--forecasts", str(fc),
                   "--control-dir", str(root / "control"), "--segment", "s001", "--out", str(out)])
    assert rc == 0 and out.is_file() and out.with_suffix(".csv").is_file()


def test_help_and_metadata_entries_skipped(dataset, tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["simulate", "--help"])
    assert exc.value.code == 0
    root, index, cfg, fc = dataset
    with np.load(fc) as z:
        arrays = dict(z)
    extra = tmp_path / "fc.npz"
    np.savez(extra, **arrays, ts=np.float64(TS), horizon=np.int64(H))
    out = simulate.main(cfg, index, extra, root / "control", "s001", tmp_path / "s.npz")
    with np.load(out["npz"]) as z:
        assert list(z["controllers"]) == ["traditional", "persistence", "oracle", "feedforward"]


def test_adaptive_and_supervised_controllers_through_the_stage(dataset, tmp_path):
    root, index, cfg, fc = dataset
    cfg2 = {**cfg, "controllers": ["feedforward", "feedforward_adaptive", "supervised"]}
    out = simulate.main(cfg2, index, fc, root / "control", "s001", tmp_path / "s001.npz")
    with np.load(out["npz"]) as z:
        names = list(z["controllers"])
        assert names == ["traditional", "persistence", "oracle", "feedforward", "feedforward_adaptive", "supervised"]
        active = z["extra_supervised_active"]
        assert active.shape == (2, N) and 0.0 <= active.min() and active.max() <= 1.0
        valid = int(z["valid_from"])
        rms = {c: np.std(z[f"residual_{c}"][:, valid:].astype(float), axis=1) for c in names}
    # on this stationary signal the adaptive filter does at least as well as the static one (5 % slack)
    assert np.all(rms["feedforward_adaptive"] <= 1.05 * rms["feedforward"])
    assert np.all(rms["supervised"] <= 1.05 * np.minimum(rms["traditional"], rms["feedforward_adaptive"]))
    events = pd.read_csv(out["events"])
    assert list(events.columns[:2]) == ["segment_id", "controller"]
    assert set(events["controller"]) <= {"supervised", "feedforward_adaptive"}


def test_downstream_sensing_through_the_stage(dataset, tmp_path):
    """Downstream, exact mirror model, no noise: the d_hat controllers equal their upstream results;
    the traditional PID differs (it acts on the measured residual, the delay inside its loop)."""
    root, index, cfg, fc = dataset
    ctl = tmp_path / "control"
    slow = {**cfg, "control": {**cfg["control"], "pid": {"tune": False, "kp": 0.2, "ki": 0.1, "kd": 2e-4}}}
    tune.main(slow, index, ctl)  # gains stable with the delay inside the loop too
    up = simulate.main(slow, index, fc, ctl, "s001", tmp_path / "up.npz")
    down_cfg = {**slow, "control": {**slow["control"], "sensing": "downstream"}}
    with pytest.raises(ConfigError, match="models-dir"):
        simulate.main(down_cfg, index, fc, ctl, "s001", tmp_path / "down.npz")
    down = simulate.main(down_cfg, index, fc, ctl, "s001", tmp_path / "down.npz", models_dir=tmp_path)
    with np.load(up["npz"]) as a, np.load(down["npz"]) as b:
        np.testing.assert_allclose(b["residual_feedforward"], a["residual_feedforward"], atol=1e-5)
        assert not np.allclose(b["residual_traditional"], a["residual_traditional"], atol=1e-3)


@pytest.fixture(scope="module")
def three_segments(tmp_path_factory):
    root = tmp_path_factory.mktemp("batch")
    rows = []
    for i in range(3):
        seg = Segment(f"s{i:03d}", series(10 + i), TS, f"2024-01-01T1{i}:00:00",
                      role="train" if i == 0 else "test", source="synthetic", units="px")
        rows.append(seg.index_row(write_segment(root / "data", seg)))
    index = write_index(root / "data", rows)
    cfg = {"model": {"horizon": H}, "predictors": ["persistence"],
           "controllers": ["feedforward", "feedforward_adaptive", "supervised"],
           "control": {"pid": {"tune": False, "kp": 0.3, "ki": 0.5, "kd": 5e-4}, "feedforward": {"taps": 16}}}
    tune.main(cfg, index, root / "control")
    return root, index, cfg


def test_batch_writes_the_files_of_one_job_per_segment(three_segments, tmp_path):
    """A batch of segments in one process gives identical arrays and tables to one job per segment."""
    from predictive_pointing.stages import forecast

    root, index, cfg = three_segments
    ids = ["s000", "s001", "s002"]
    one = tmp_path / "one"
    for seg in ids:
        forecast.main(cfg, index, tmp_path, segment=seg, out=one / "forecasts" / f"{seg}.npz")
        simulate.main(cfg, index, one / "forecasts" / f"{seg}.npz", root / "control", seg, one / "simulate" / f"{seg}.npz")
    batch = tmp_path / "batch"
    manifest = batch / "simulate" / "batches" / "000.json"
    rc = cli.main(["simulate", "--config", json.dumps(cfg), "--index", str(index), "--forecast", "--models-dir",
                   str(tmp_path), "--control-dir", str(root / "control"), "--segments", *ids,
                   "--sim-dir", str(batch / "simulate"), "--forecasts-dir", str(batch / "forecasts"),
                   "--manifest", str(manifest)])
    assert rc == 0
    listed = json.loads(manifest.read_text())
    assert listed["segments"] == ids and set(listed["files"]["s001"]) == {"forecasts", "npz", "csv", "events", "bound"}
    assert "bound" not in listed["files"]["s000"]  # the training segment has no bound row
    for seg in ids:
        for rel in (f"forecasts/{seg}.npz", f"simulate/{seg}.npz"):
            with np.load(one / rel) as a, np.load(batch / rel) as b:
                assert sorted(a.files) == sorted(b.files)
                for key in a.files:
                    np.testing.assert_array_equal(a[key], b[key], err_msg=f"{rel}: {key}")
        for rel in (f"simulate/{seg}.csv", f"simulate/events/{seg}.csv") + ((f"simulate/bound/{seg}.csv",) if seg != "s000" else ()):
            assert (one / rel).read_bytes() == (batch / rel).read_bytes(), rel


def test_batch_needs_its_folders(three_segments, capsys):
    root, index, cfg = three_segments
    rc = cli.main(["simulate", "--config", json.dumps(cfg), "--index", str(index), "--control-dir",
                   str(root / "control"), "--segments", "s001"])
    assert rc != 0 and "--sim-dir" in capsys.readouterr().err

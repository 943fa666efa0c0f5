"""The retrain policy's plan: caught one minute late, from the reference the model in force was trained on."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing.data.segments import Segment, read_index, write_index, write_segment
from predictive_pointing.errors import DataError
from predictive_pointing.forecast.retrain import model_for, read_plan, retrain_plan, triggers

TS = 0.244e-3
N = 20000
DIAG = {"nperseg": 4096, "fmax_hz": 300.0, "excess_db": 10.0, "prominence_db": 6.0}
#: segment -> lines it carries (Hz); s0 trains
LINES = {"s0": [], "s1": [], "s2": [50.0], "s3": [50.0], "s4": [], "s5": [120.0], "s6": [120.0], "s7": []}


@pytest.fixture(scope="module")
def index(tmp_path_factory):
    root = tmp_path_factory.mktemp("retrain")
    t = np.arange(N) * TS
    rows = []
    for i, (sid, lines) in enumerate(LINES.items()):
        rng = np.random.default_rng(i)
        xy = np.cumsum(rng.normal(size=(2, N)), axis=1) * 0.01 + 0.2 * rng.normal(size=(2, N))
        for f in lines:
            xy += 0.5 * np.sin(2 * np.pi * f * t + i)
        seg = Segment(sid, xy, TS, f"2024-01-01T{10 + i:02d}:00:00", role="train" if i == 0 else "test",
                      source="synthetic")
        rows.append(seg.index_row(write_segment(root, seg)))
    rows = rows[:1] + rows[:0:-1]  # index rows out of time order: the plan sorts by start time
    return read_index(write_index(root, rows))


def test_plan_catches_each_new_line_one_minute_late(index, tmp_path):
    plan = retrain_plan(index, DIAG)
    assert list(plan["segment_id"]) == ["s1", "s2", "s3", "s4", "s5", "s6", "s7"]
    assert list(plan["model_from"]) == ["", "", "s2", "s2", "s2", "s5", "s5"]
    assert list(plan["trigger"]) == [False, False, True, False, False, True, False]
    assert abs(float(plan.loc[2, "novel_peaks_hz"].split(";")[0]) - 50.0) < 0.5
    assert plan.loc[3, "novel_peaks_hz"] == ""  # s3 repeats s2's line: not novel for the model trained on s2
    assert triggers(plan) == ["s2", "s5"]
    plan.to_csv(tmp_path / "plan.csv", index=False)
    back = read_plan(tmp_path / "plan.csv")
    assert model_for(back, "s1", tmp_path).name == "patchmlp.pt"
    assert model_for(back, "s7", tmp_path) == tmp_path / "retrained" / "s5.pt"
    with pytest.raises(DataError, match="no test segment"):
        model_for(back, "s0", tmp_path)
    with pytest.raises(DataError, match="retrain stage"):
        read_plan(tmp_path / "missing.csv")


def test_fine_tune_learns_the_new_line_and_keeps_the_scaler(tmp_path):
    import torch

    from predictive_pointing.forecast.retrain import fine_tune
    from predictive_pointing.model.checkpoint import save_checkpoint
    from predictive_pointing.model.patch_mlp import PatchMLPConfig
    from predictive_pointing.model.train import train_patchmlp

    torch.set_num_threads(1)
    cfg = PatchMLPConfig(window=200, patch=20, d_model=16, hidden=(32, 16), batch_size=64, chunk=128, epochs=3,
                         init="linear", init_orders=(4, 8, 16))
    rng = np.random.default_rng(0)
    t = np.arange(3000) * TS
    base = np.vstack([np.sin(2 * np.pi * 21 * t), 0.5 * np.cos(2 * np.pi * 37 * t) + 3.0]) + 0.05 * rng.normal(size=(2, 3000))
    first = train_patchmlp(base, TS, cfg, threads=1, progress=False)
    save_checkpoint(tmp_path / "patchmlp.pt", first.model, first.scaler, ts=TS)
    new = base + 0.4 * np.sin(2 * np.pi * 73 * t)
    res = fine_tune(tmp_path / "patchmlp.pt", new, TS, epochs=4, lr=1e-3, threads=1)
    h = res.history
    assert h["init"] == "given"
    assert min(h["val_loss"]) < h["init_val_loss"]  # the fine-tune improves on the old model for the new minute
    np.testing.assert_array_equal(res.scaler.lo, first.scaler.lo)  # scaler of the original training
    # the registry puts the fine-tuned model in force where the plan says, the original elsewhere
    from predictive_pointing.forecast.patchmlp_forecaster import PatchMLPForecaster
    from predictive_pointing.forecast.registry import load_forecaster

    save_checkpoint(tmp_path / "retrained" / "s2.pt", res.model, res.scaler, ts=TS)
    pd.DataFrame({"segment_id": ["s2", "s3"], "start_time": ["", ""], "model_from": ["", "s2"],
                  "trigger": [False, True], "novel_peaks_hz": ["", "73.0"]}).to_csv(tmp_path / "retrained" / "plan.csv",
                                                                                    index=False)
    cfg_h = {"model": {"horizon": cfg.horizon}}
    want = PatchMLPForecaster.from_checkpoint(tmp_path / "retrained" / "s2.pt", method="plain").predict(new)
    got = load_forecaster("patchmlp_retrained", cfg_h, tmp_path, method="plain", device="cpu", segment_id="s3")
    np.testing.assert_array_equal(got.predict(new), want)
    orig = load_forecaster("patchmlp_retrained", cfg_h, tmp_path, method="plain", device="cpu", segment_id="s2")
    assert not np.allclose(orig.predict(new)[:, 500:], want[:, 500:])


def test_retrain_stage_writes_a_checkpoint_the_registry_loads(tmp_path):
    """The stage's fine-tuned checkpoint (with its history) loads with weights_only=True."""
    import torch

    from predictive_pointing.forecast.registry import load_forecaster
    from predictive_pointing.model.checkpoint import save_checkpoint
    from predictive_pointing.model.patch_mlp import PatchMLPConfig
    from predictive_pointing.model.train import train_patchmlp
    from predictive_pointing.stages import retrain

    torch.set_num_threads(1)
    tiny = dict(window=200, patch=20, d_model=16, hidden=[32, 16], batch_size=64, chunk=128, epochs=2,
                init="linear", init_orders=[4, 8])
    rng = np.random.default_rng(1)
    t = np.arange(3000) * TS
    rows = []
    for i in range(3):
        xy = np.vstack([np.sin(2 * np.pi * 21 * t + i), np.cos(2 * np.pi * 37 * t)]) + 0.05 * rng.normal(size=(2, 3000))
        seg = Segment(f"s{i}", xy, TS, f"2024-01-01T1{i}:00:00", role="train" if i == 0 else "test", source="synthetic")
        rows.append(seg.index_row(write_segment(tmp_path / "data", seg)))
        if i == 0:
            first = train_patchmlp(xy, TS, PatchMLPConfig(**tiny), threads=1, progress=False)
    index = write_index(tmp_path / "data", rows)
    save_checkpoint(tmp_path / "models" / "patchmlp.pt", first.model, first.scaler, ts=TS)
    cfg = {"model": {**tiny, "threads": 1}, "retrain": {"epochs": 1, "lr": 1e-4}}
    out = retrain.fine_tune_main(cfg, index, tmp_path / "models", "s1", tmp_path / "models" / "retrained" / "s1.pt", 1)
    pd.DataFrame({"segment_id": ["s2"], "start_time": [""], "model_from": ["s1"], "trigger": [True],
                  "novel_peaks_hz": [""]}).to_csv(out.parent / "plan.csv", index=False)
    f = load_forecaster("patchmlp_retrained", {"model": {"horizon": 5}}, tmp_path / "models", device="cpu",
                        segment_id="s2")
    assert f.name == "patchmlp_retrained" and np.isfinite(f.predict(first_xy(tmp_path))[:, 300:]).all()


def first_xy(root):
    from predictive_pointing.data.segments import read_index, read_segment

    idx = read_index(root / "data" / "index.csv")
    r = idx.iloc[0]
    return read_segment(r["path"], r).xy

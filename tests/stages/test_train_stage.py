"""Stage train on a tiny prepared dataset: files, history, checkpoint, linear model."""

import argparse
import json

import numpy as np
import pytest
import torch

from predictive_pointing import config as config_mod
from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.forecast.linear import LinearForecaster
from predictive_pointing.model.checkpoint import load_checkpoint
from predictive_pointing.stages import train as train_stage

torch.set_num_threads(1)
TS = 2.44e-4
CFG = {
    "model": {"window": 200, "patch": 20, "d_model": 16, "hidden": [32, 16], "horizon": 5, "epochs": 2,
              "batch_size": 64, "chunk": 256, "trainer": "fast", "device": "cpu", "threads": 1},
    "linear": {"orders": [4, 8], "ridge": 1e-6},
    "predictors": ["persistence", "linear", "patchmlp"],
}


def make_dataset(folder, source="synthetic"):
    rng = np.random.default_rng(0)
    rows = []
    for i, (n, role) in enumerate([(1500, "train"), (700, "test")]):
        t = np.arange(n) * TS
        xy = np.vstack([np.sin(2 * np.pi * 21 * t) + 0.05 * rng.standard_normal(n),
                        5 + np.cos(2 * np.pi * 37 * t) + 0.05 * rng.standard_normal(n)])
        seg = Segment(f"seg{i:03d}", xy, TS, f"2024-01-01T00:0{i}:00", role=role, source=source,
                      provenance="test", units="px")
        rows.append(seg.index_row(write_segment(folder, seg)))
    return write_index(folder, rows)


def test_help():
    parser = argparse.ArgumentParser()
    train_stage.add_parser(parser.add_subparsers())
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["train", "--help"])
    assert exc.value.code == 0


def test_train_all(tmp_path):
    index = make_dataset(tmp_path / "data")
    models = tmp_path / "models"
    written = train_stage.main(CFG, index, models, model="all", threads=1, progress=False)
    for name in ("patchmlp.pt", "patchmlp_history.json", "loss_curve.png", "loss_curve.pdf",
                 "linear.npz", "linear_history.json"):
        assert (models / name).is_file() and (models / name) in written
    hist = json.loads((models / "patchmlp_history.json").read_text())
    assert len(hist["val_loss"]) == 2 and hist["provenance"]["segment_id"] == "seg000"
    assert hist["provenance"]["source"] == "synthetic" and hist["threads"] == 1
    model, scaler, meta = load_checkpoint(models / "patchmlp.pt")
    assert model.cfg.window == 200 and meta["best_epoch"] == hist["best_epoch"]
    assert LinearForecaster.load(models / "linear.npz").order in (4, 8)


@pytest.mark.skipif(not config_mod.SCHEMA_PATH.is_file(), reason="config schema not written yet")
def test_cli_inline_json(tmp_path):
    from predictive_pointing.cli import main as cli_main

    index = make_dataset(tmp_path / "data", source="local")
    cfg = json.dumps({k: CFG[k] for k in ("model", "linear")})
    rc = cli_main(["train", "--config", cfg, "--index", str(index), "--models-dir", str(tmp_path / "m"),
                   "--model", "linear", "--threads", "1"])
    assert rc == 0 and (tmp_path / "m" / "linear.npz").is_file()

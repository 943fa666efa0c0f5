"""Stage train on a tiny prepared dataset: files, history, checkpoint, linear model."""

import argparse
import json

import numpy as np
import pytest
import torch

from predictive_pointing import config as config_mod
from predictive_pointing.forecast.linear import LinearForecaster
from predictive_pointing.model.checkpoint import load_checkpoint
from predictive_pointing.stages import train as train_stage

from tiny_dataset import CFG, TS, make_dataset  # noqa: E402

torch.set_num_threads(1)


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


def test_train_linear_warm_start_not_worse_than_linear(tmp_path):
    """init linear: the saved Patch-MLP's validation MSE is at most the warm start's, which is linear's."""
    index = make_dataset(tmp_path / "data")
    models = tmp_path / "models"
    cfg = {**CFG, "model": {**CFG["model"], "init": "linear", "init_orders": [4, 8], "finetune_lr": 1e-5}}
    train_stage.main(cfg, index, models, model="all", threads=1, progress=False)
    hist = json.loads((models / "patchmlp_history.json").read_text())
    lin = json.loads((models / "linear_history.json").read_text())
    assert hist["init"] == "linear" and hist["linear_warm_start"]["order"] == lin["order"]
    assert hist["init_val_loss"] == pytest.approx(min(lin["val_mse"]), rel=1e-4)
    _, _, meta = load_checkpoint(models / "patchmlp.pt")
    assert meta["init"] == "linear" and meta["best_val_loss"] <= meta["init_val_loss"]


@pytest.mark.skipif(not config_mod.SCHEMA_PATH.is_file(), reason="config schema not written yet")
def test_cli_inline_json(tmp_path):
    from predictive_pointing.cli import main as cli_main

    index = make_dataset(tmp_path / "data", source="local")
    cfg = json.dumps({k: CFG[k] for k in ("model", "linear")})
    rc = cli_main(["train", "--config", cfg, "--index", str(index), "--models-dir", str(tmp_path / "m"),
                   "--model", "linear", "--threads", "1"])
    assert rc == 0 and (tmp_path / "m" / "linear.npz").is_file()

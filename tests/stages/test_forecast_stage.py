"""Stage forecast: per-predictor arrays + warmup for one segment, and the validation table."""

import argparse
import json

import numpy as np
import pandas as pd
import pytest
import torch

from predictive_pointing import config as config_mod
from predictive_pointing.errors import ConfigError, DataError
from predictive_pointing.stages import forecast as forecast_stage
from predictive_pointing.stages import train as train_stage

from predictive_pointing.data.segments import Segment, write_index, write_segment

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


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("fc")
    index = make_dataset(root / "data")
    train_stage.main(CFG, index, root / "models", model="all", threads=1, progress=False)
    return root, index


def test_help():
    parser = argparse.ArgumentParser()
    forecast_stage.add_parser(parser.add_subparsers())
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["forecast", "--help"])
    assert exc.value.code == 0


def test_forecast_segment(trained):
    root, index = trained
    out = root / "fc" / "seg001.npz"
    forecast_stage.main(CFG, index, root / "models", segment="seg001", out=out, threads=1, method="plain")
    with np.load(out) as z:
        assert sorted(z.files) == ["linear", "oracle", "patchmlp", "persistence", "warmup"]
        assert int(z["warmup"]) == 204
        for name in ("linear", "oracle", "patchmlp", "persistence"):
            assert z[name].shape == (2, 700) and z[name].dtype == np.float32
        assert np.all(np.isnan(z["patchmlp"][:, :204])) and np.all(np.isfinite(z["patchmlp"][:, 204:]))
        seg = np.load(root / "data" / "segments" / "seg001.npz")
        np.testing.assert_allclose(z["oracle"][0], seg["x"].astype(np.float32))


def test_validation_table(trained):
    root, index = trained
    out = root / "tables" / "validation_mse.csv"
    forecast_stage.main(CFG, index, root / "models", validation_table=out, threads=1, method="plain")
    table = pd.read_csv(out)
    assert list(table["predictor"]) == ["persistence", "linear", "patchmlp", "oracle"]
    assert table.loc[table.predictor == "oracle", "mse_scaled"].item() == 0.0


def test_errors(trained):
    root, index = trained
    with pytest.raises(ConfigError):
        forecast_stage.main(CFG, index, root / "models", threads=1)
    with pytest.raises(DataError, match="nope"):
        forecast_stage.main(CFG, index, root / "models", segment="nope", out=root / "x.npz", method="plain")


@pytest.mark.skipif(not config_mod.SCHEMA_PATH.is_file(), reason="config schema not written yet")
def test_cli(trained):
    from predictive_pointing.cli import main as cli_main

    root, index = trained
    cfg = json.dumps({k: CFG[k] for k in ("model", "predictors")})
    out = root / "cli.npz"
    rc = cli_main(["forecast", "--config", cfg, "--index", str(index), "--models-dir", str(root / "models"),
                   "--segment", "seg001", "--out", str(out), "--method", "plain", "--threads", "1"])
    assert rc == 0 and out.is_file()

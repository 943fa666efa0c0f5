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


from tiny_dataset import CFG, TS, make_dataset  # noqa: E402

torch.set_num_threads(1)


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

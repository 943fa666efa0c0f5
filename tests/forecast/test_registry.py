"""Registry: names -> forecasters, and the validation MSE table."""

import numpy as np
import pytest
import torch

from predictive_pointing.errors import CheckpointError, ConfigError
from predictive_pointing.forecast.linear import LinearForecaster
from predictive_pointing.forecast.patchmlp_forecaster import PatchMLPForecaster
from predictive_pointing.forecast.registry import PREDICTORS, load_forecaster, validation_table
from predictive_pointing.model.checkpoint import save_checkpoint
from predictive_pointing.model.patch_mlp import PatchMLPConfig
from predictive_pointing.model.train import train_patchmlp

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16), horizon=5, epochs=2, chunk=256)
CFG = {"model": {"horizon": 5}}


def _xy(n=1500):
    rng = np.random.default_rng(0)
    t = np.arange(n) * 2.44e-4
    return np.vstack([np.sin(2 * np.pi * 21 * t) + 0.05 * rng.standard_normal(n),
                      10 + np.cos(2 * np.pi * 37 * t) + 0.05 * rng.standard_normal(n)])


def test_names_and_files(tmp_path):
    assert PREDICTORS == ("persistence", "linear", "patchmlp", "patchmlp_retrained", "oracle")
    assert load_forecaster("persistence", CFG, tmp_path).name == "persistence"
    assert load_forecaster("oracle", CFG, tmp_path).warmup == 0
    with pytest.raises(ConfigError, match="unknown predictor"):
        load_forecaster("lstm", CFG, tmp_path)
    with pytest.raises(CheckpointError):
        load_forecaster("linear", CFG, tmp_path)
    with pytest.raises(CheckpointError):
        load_forecaster("patchmlp", CFG, tmp_path, method="plain")
    LinearForecaster(5, orders=(4,), window=200).fit(_xy(), 1.0).save(tmp_path / "linear.npz")
    assert load_forecaster("linear", CFG, tmp_path).order == 4
    with pytest.raises(ConfigError):
        load_forecaster("linear", {"model": {"horizon": 3}}, tmp_path)


def test_validation_table_matches_training_loss(tmp_path):
    xy = _xy()
    res = train_patchmlp(xy, 2.44e-4, PatchMLPConfig(**TINY), threads=1, progress=False)
    save_checkpoint(tmp_path / "patchmlp.pt", res.model, res.scaler, 2.44e-4)
    LinearForecaster(5, orders=(4, 8), window=200).fit(xy, 1.0).save(tmp_path / "linear.npz")
    fs = {n: load_forecaster(n, CFG, tmp_path, method="plain") for n in PREDICTORS}
    assert isinstance(fs["patchmlp"], PatchMLPForecaster)
    table = validation_table(xy, 2.44e-4, fs, 0.2)
    assert list(table.columns) == ["predictor", "mse_scaled", "mse_x", "mse_y", "n_samples"]
    row = table.set_index("predictor")
    assert row.loc["oracle", "mse_scaled"] == 0.0
    assert (row["n_samples"] == 1500 - 1200 - 204).all()
    # same samples and units as the trainer's validation loss
    assert row.loc["patchmlp", "mse_scaled"] == pytest.approx(res.history["best_val_loss"], rel=1e-4)
    assert row.loc["linear", "mse_scaled"] < row.loc["persistence", "mse_scaled"]
    # outside the test segments (no plan entry) the retrained predictor is the original model
    assert row.loc["patchmlp_retrained", "mse_scaled"] == row.loc["patchmlp", "mse_scaled"]


def test_keyword_defaults_are_the_schemas():
    from schema_defaults import assert_signature_defaults  # tests/helpers

    # method: the forecast stage's --method option (no config key); segment_id: per call
    assert_signature_defaults(load_forecaster, {"device": "model.device"}, not_config={"method", "segment_id"})

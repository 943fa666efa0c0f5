"""model.device: auto | cpu | cuda mean the same for training, batch inference and forecasting."""

import pytest
import torch

from predictive_pointing.errors import ConfigError
from predictive_pointing.model import device as device_mod
from predictive_pointing.model.device import resolve_device

torch.set_num_threads(1)


def test_cpu_and_auto(monkeypatch):
    assert resolve_device("cpu") == torch.device("cpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto").type == "cuda"
    assert resolve_device("cpu") == torch.device("cpu")  # cpu stays cpu where a GPU is present


def test_cuda_absent_is_a_one_line_error(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ConfigError) as exc:
        resolve_device("cuda")
    msg = str(exc.value)
    assert "model.device" in msg and "no CUDA device" in msg and "auto" in msg and "\n" not in msg


def test_unknown_value(monkeypatch):
    with pytest.raises(ConfigError, match="model.device: expected one of auto, cpu, cuda"):
        resolve_device("tpu")


def test_schema_allows_exactly_the_resolvers_choices():
    from predictive_pointing.config import load_config, load_schema

    enum = load_schema()["properties"]["model"]["properties"]["device"]["enum"]
    assert tuple(enum) == device_mod.CHOICES
    assert load_config({})["model"]["device"] == "auto"


def test_training_uses_the_resolver(monkeypatch):
    from predictive_pointing.model import train
    from predictive_pointing.model.patch_mlp import PatchMLPConfig

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert train.resolve_device is resolve_device
    cfg = PatchMLPConfig(window=40, patch=10, d_model=4, hidden=(8,), horizon=2, epochs=1, chunk=64)
    xy = torch.randn(2, 400, generator=torch.Generator().manual_seed(0)).double().numpy()
    res = train.train_patchmlp(xy, 1e-3, cfg, threads=1, device="auto", progress=False)
    assert res.history["device"] == "cpu"
    with pytest.raises(ConfigError, match="no CUDA device"):
        train.train_patchmlp(xy, 1e-3, cfg, threads=1, device="cuda", progress=False)


def test_forecasting_puts_the_model_where_model_device_says(monkeypatch, tmp_path):
    # batch inference used to run on the CPU whatever model.device said: the checkpoint was
    # always loaded there. "meta" stands in for a GPU: a device other than the CPU.
    from predictive_pointing.forecast.registry import load_forecaster
    from predictive_pointing.model.checkpoint import save_checkpoint
    from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig

    cfg = PatchMLPConfig(window=40, patch=10, d_model=4, hidden=(8,), horizon=2)
    xy = torch.randn(2, 400, generator=torch.Generator().manual_seed(1)).double().numpy()
    save_checkpoint(tmp_path / "patchmlp.pt", PatchMLP(cfg), MinMaxScaler.fit(xy), 1e-3)
    asked = []

    def fake(device="auto"):
        asked.append(device)
        return torch.device("meta")

    monkeypatch.setattr(device_mod, "resolve_device", fake)
    f = load_forecaster("patchmlp", {"model": {"horizon": 2}}, tmp_path, method="plain", device="cuda")
    assert asked == ["cuda"]
    assert next(f.model.parameters()).device.type == "meta"


def test_forecast_stage_passes_model_device(monkeypatch, tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "helpers"))
    from tiny_dataset import CFG, make_dataset

    from predictive_pointing.forecast import registry
    from predictive_pointing.stages import forecast as forecast_stage

    index = make_dataset(tmp_path / "data")
    seen = []
    real = registry.load_forecaster

    def spy(name, cfg, models_dir, method="fast", device="auto", segment_id=None):
        seen.append((name, device))
        return real(name, cfg, models_dir, method=method, device=device, segment_id=segment_id)

    monkeypatch.setattr(registry, "load_forecaster", spy)
    cfg = {**CFG, "predictors": ["persistence"], "model": {**CFG["model"], "device": "cpu"}}
    forecast_stage.main(cfg, index, tmp_path / "models", segment="seg001", out=tmp_path / "f.npz", threads=1)
    assert seen and all(d == "cpu" for _, d in seen)


def test_keyword_defaults_are_the_schemas():
    from schema_defaults import assert_signature_defaults  # tests/helpers

    assert_signature_defaults(resolve_device, {"device": "model.device"})

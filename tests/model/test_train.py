"""Trainers: temporal split, repeatability, best-validation weights, fast == plain loss."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from predictive_pointing.errors import ConfigError, DataError
from predictive_pointing.model.patch_mlp import PatchMLP, PatchMLPConfig
from predictive_pointing.model.train import (
    _fast_chunks, evaluate_fast, fast_chunk, fast_outputs, gather_windows, resolve_device,
    train_patchmlp, window_split,
)

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16), batch_size=64, chunk=128, epochs=3)


def _series(n=1400, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 2.44e-4
    return np.vstack([np.sin(2 * np.pi * 21 * t) + 0.1 * rng.standard_normal(n),
                      0.5 * np.cos(2 * np.pi * 37 * t) + 0.1 * rng.standard_normal(n) + 3.0])


def test_window_split_never_crosses_boundary():
    cfg = PatchMLPConfig(**TINY)
    ws = window_split(1200, cfg)
    assert ws.split == 960
    last_train_target = ws.n_train - 1 + cfg.window - 1 + cfg.horizon
    assert last_train_target == ws.split - 1
    last_val_target = ws.split + ws.n_val - 1 + cfg.window - 1 + cfg.horizon
    assert last_val_target == 1199
    with pytest.raises(DataError):
        window_split(1000, cfg)


def test_fast_chunks_cover_every_window_once():
    rng = np.random.default_rng(3)
    for _ in range(3):
        chunks = _fast_chunks(rng, 1000, 64)
        covered = np.concatenate([np.arange(a, b) for a, b in chunks])
        assert np.array_equal(np.sort(covered), np.arange(1000))
        assert max(b - a for a, b in chunks) <= 64


def test_fast_and_plain_compute_same_loss_and_gradient():
    torch.manual_seed(0)
    cfg = PatchMLPConfig(**TINY)
    m = PatchMLP(cfg).double()
    series = torch.rand(2, 600, dtype=torch.float64)
    j0, j1 = 37, 137
    x, y = gather_windows(series, torch.arange(j0, j1), cfg)
    loss_plain = F.mse_loss(m(x), y)
    g_plain = torch.autograd.grad(loss_plain, list(m.parameters()))
    piece, y2 = fast_chunk(series, j0, j1, cfg)
    assert torch.equal(y, y2)
    loss_fast = F.mse_loss(fast_outputs(m, piece), y2)
    g_fast = torch.autograd.grad(loss_fast, list(m.parameters()))
    torch.testing.assert_close(loss_fast, loss_plain, rtol=1e-10, atol=1e-12)
    for a, b in zip(g_fast, g_plain):
        torch.testing.assert_close(a, b, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("trainer", ["plain", "fast"])
def test_repeatable_and_best_weights_returned(trainer):
    xy = _series()
    cfg = PatchMLPConfig(**TINY, trainer=trainer, lr=3e-3)
    r1 = train_patchmlp(xy, 2.44e-4, cfg, threads=1, progress=False, provenance={"segment_id": "s"})
    r2 = train_patchmlp(xy, 2.44e-4, cfg, threads=1, progress=False)
    h = r1.history
    assert h["train_loss"] == r2.history["train_loss"] and h["val_loss"] == r2.history["val_loss"]
    assert len(h["val_loss"]) == 3 and h["best_epoch"] == int(np.argmin(h["val_loss"])) + 1
    # the returned weights are the best epoch's: their validation loss is the best one
    ws = window_split(xy.shape[1], cfg)
    series = torch.from_numpy(r1.scaler.transform(xy).astype(np.float32))
    assert evaluate_fast(r1.model, series, ws.split, ws.n_val) == pytest.approx(h["best_val_loss"], rel=1e-6)
    for key in ("epoch_seconds", "total_seconds", "git_revision", "torch_version", "config", "n_parameters",
                "n_train_windows", "n_val_windows", "threads", "device"):
        assert key in h
    assert h["provenance"] == {"segment_id": "s"} and h["trainer"] == trainer
    assert h["n_parameters"] == r1.model.n_parameters()


def test_validation_loss_equals_plain_evaluation():
    torch.manual_seed(0)
    cfg = PatchMLPConfig(**TINY)
    m = PatchMLP(cfg).eval()
    series = torch.rand(2, 900)
    x, y = gather_windows(series, torch.arange(500, 500 + 150), cfg)
    with torch.no_grad():
        want = float(F.mse_loss(m(x), y))
    assert evaluate_fast(m, series, 500, 150, block=64) == pytest.approx(want, rel=1e-4)


def test_device_errors():
    assert resolve_device("cpu").type == "cpu"
    with pytest.raises(ConfigError):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="CUDA"):
            resolve_device("cuda")


def test_bad_input():
    cfg = PatchMLPConfig(**TINY)
    with pytest.raises(DataError):
        train_patchmlp(np.full((2, 1400), np.nan), 1.0, cfg, threads=1, progress=False)
    with pytest.raises(DataError):
        train_patchmlp(np.zeros((3, 1400)), 1.0, cfg, threads=1, progress=False)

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

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16), batch_size=64, chunk=128, epochs=3, init="random")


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
    with pytest.raises(ConfigError, match="model.init_orders"):
        train_patchmlp(_series(), 1.0, PatchMLPConfig(**{**WARM, "init_orders": (400,)}), threads=1, progress=False)
    cfg = PatchMLPConfig(**TINY)
    with pytest.raises(DataError):
        train_patchmlp(np.full((2, 1400), np.nan), 1.0, cfg, threads=1, progress=False)
    with pytest.raises(DataError):
        train_patchmlp(np.zeros((3, 1400)), 1.0, cfg, threads=1, progress=False)


WARM = dict(TINY, init="linear", init_orders=(4, 8, 16), init_ridge=1e-6)


def test_linear_warm_start_equals_the_linear_forecaster():
    """Known answer: at step 0 the Patch-MLP's forecast is the LS linear predictor's (to ~1e-5 scaled)."""
    from predictive_pointing.forecast.linear import LinearForecaster
    from predictive_pointing.model.infer import predict_windows_plain
    from predictive_pointing.model.train import linear_warm_start
    from predictive_pointing.model.patch_mlp import MinMaxScaler

    xy = _series()
    cfg = PatchMLPConfig(**WARM)
    torch.manual_seed(0)
    m = PatchMLP(cfg)
    warm = linear_warm_start(m, xy, cfg)
    lin = LinearForecaster(cfg.horizon, orders=cfg.init_orders, ridge=cfg.init_ridge, window=cfg.window,
                           val_fraction=cfg.val_fraction).fit(xy)
    assert warm["order"] == lin.order and warm["val_mse"] == pytest.approx(float(lin.val_mse.min()))
    scaler = MinMaxScaler.fit(xy)
    z = scaler.transform(xy)
    got = predict_windows_plain(m, z.astype(np.float32))  # (2, n - N + 1): window j -> sample j + N - 1 + h
    want = scaler.transform(lin.predict(xy))  # (2, n), NaN before the linear warm-up
    off = cfg.window - 1 + cfg.horizon
    np.testing.assert_allclose(got[:, : xy.shape[1] - off], want[:, off:], rtol=0, atol=1e-5)


@pytest.mark.parametrize("trainer", ["plain", "fast"])
def test_warm_start_is_never_worse_than_linear(trainer):
    """The returned (best-validation) weights are never worse than the warm start, which is linear's MSE."""
    xy = _series()
    good = train_patchmlp(xy, 2.44e-4, PatchMLPConfig(**WARM, trainer=trainer, finetune_lr=1e-4), threads=1,
                          progress=False).history
    lin_val = good["linear_warm_start"]["val_mse"]
    assert good["init"] == "linear" and good["lr"] == 1e-4
    assert good["init_val_loss"] == pytest.approx(lin_val, rel=1e-4)  # fails if the warm start is broken
    assert good["best_val_loss"] <= good["init_val_loss"]
    assert good["best_val_loss"] == min([good["init_val_loss"], *good["val_loss"]])
    # an absurd fine-tuning LR wrecks training: the best weights stay the warm start's (epoch 0)
    cfg = PatchMLPConfig(**WARM, trainer=trainer, finetune_lr=1.0, lr_schedule="constant")
    res = train_patchmlp(xy, 2.44e-4, cfg, threads=1, progress=False)
    h = res.history
    assert min(h["val_loss"]) > h["init_val_loss"] and h["best_epoch"] == 0
    ws = window_split(xy.shape[1], cfg)
    series = torch.from_numpy(res.scaler.transform(xy).astype(np.float32))
    assert evaluate_fast(res.model, series, ws.split, ws.n_val) == pytest.approx(lin_val, rel=1e-4)


def test_random_init_uses_lr_and_reports_epoch_zero():
    h = train_patchmlp(_series(), 2.44e-4, PatchMLPConfig(**TINY, lr=2e-3), threads=1, progress=False).history
    assert h["init"] == "random" and h["lr"] == 2e-3 and h["linear_warm_start"] is None
    assert h["init_val_loss"] > h["best_val_loss"]  # random weights are far off; training improves on them
    assert len(h["elapsed_s"]) == 3 and all(np.diff(h["elapsed_s"]) > 0) and h["elapsed_s"][0] > h["init_elapsed_s"]


def test_epoch_losses_logged_at_info(caplog):
    import logging

    with caplog.at_level(logging.INFO, logger="predictive_pointing.model.train"):
        train_patchmlp(_series(), 2.44e-4, PatchMLPConfig(**WARM), threads=1, progress=False)
    lines = [r.getMessage() for r in caplog.records if r.levelno == logging.INFO]
    assert any("linear warm start" in s for s in lines)
    epochs = [s for s in lines if s.startswith("patchmlp epoch")]
    assert len(epochs) == 3 and "epoch 3/3" in epochs[-1] and "train MSE" in epochs[0] and "validation MSE" in epochs[0]


def test_init_from_a_trained_model_continues_from_its_weights():
    """init=(model, scaler): epoch 0 is that model on this data with its scaler; lr is cfg.lr."""
    xy = _series()
    first = train_patchmlp(xy, 2.44e-4, PatchMLPConfig(**WARM), threads=1, progress=False)
    other = _series(seed=1)
    cfg = PatchMLPConfig(**{**WARM, "lr": 3e-5, "epochs": 1})
    h = train_patchmlp(other, 2.44e-4, cfg, threads=1, progress=False, init=(first.model, first.scaler)).history
    ws = window_split(other.shape[1], cfg)
    series = torch.from_numpy(first.scaler.transform(other).astype(np.float32))
    assert h["init"] == "given" and h["lr"] == 3e-5 and h["linear_warm_start"] is None
    assert h["init_val_loss"] == pytest.approx(evaluate_fast(first.model, series, ws.split, ws.n_val), rel=1e-6)


def test_keyword_defaults_are_the_schemas():
    assert_signature_defaults(train_patchmlp, {"threads": "model.threads", "device": "model.device"},
                              not_config={"progress", "provenance", "init"})

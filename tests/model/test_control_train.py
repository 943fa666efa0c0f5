"""Control-aware training: exact linear warm start, residual known answers, item layout, training moves."""

import numpy as np
import pytest
import torch

from predictive_pointing.control.closed_loop import servo_loop
from predictive_pointing.control.feedforward import FeedforwardFIR, fit_feedforward, mirror_filter
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.model.control_train import (
    ControlTrainConfig, ItemLayout, chunk_loss, evaluate_residual, fir_as_scaled_linear, train_control_forecaster,
    train_feedforward_neural, train_through, warm_start_feedforward,
)
from predictive_pointing.model.mirror_loss import CausalResponse, impulse_response
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig
from predictive_pointing.model.train import fast_outputs

from schema_defaults import assert_schema_defaults, assert_signature_defaults  # noqa: E402 (tests/helpers)

torch.set_num_threads(1)
TS = 0.244e-3
G = mirror_tf(200.0, 0.35, TS)
L = 4
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16), horizon=L)


def twin(n=3000, seed=0, f=(23.0, 41.0), offset=(300.0, -40.0), scale=1.0):
    """Two resonant lines plus noise on large offsets (other units than the default twin)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    xy = np.vstack([2 * np.sin(2 * np.pi * f[0] * t + 0.3), 1.5 * np.sin(2 * np.pi * f[1] * t + 1.0)])
    xy += 0.3 * rng.standard_normal(xy.shape)
    return scale * xy + np.asarray(offset)[:, None]


@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-10), (torch.float32, 2e-6)])
def test_step0_is_the_linear_feedforward_command(dtype, tol):
    xy = twin(1500, scale=1e3)
    h = np.random.default_rng(1).normal(size=(2, 12))
    h[:, 0] += 1.0
    scaler = MinMaxScaler.fit(xy)
    torch.manual_seed(0)
    model = PatchMLP(PatchMLPConfig(**TINY)).to(dtype)
    warm_start_feedforward(model, h, scaler)
    s = torch.from_numpy(scaler.transform(xy)).to(dtype)
    N = model.cfg.window
    with torch.no_grad():
        cols = fast_outputs(model, s[:, : xy.shape[1] - L]).T.double().numpy()  # window j -> command at j + N - 1 + L
    u_nn = scaler.inverse(cols)
    u_lin = FeedforwardFIR(h=h, L=L, ts=TS).command(xy)[:, N - 1 + L :]
    span = (scaler.hi - scaler.lo)[:, None]
    # relative to the command's scale (the span of the data: ~1e4 here, other units)
    assert np.max(np.abs(u_nn - u_lin) / span) < tol
    # and the plain path of the network agrees (same weights, no FFT)
    with torch.no_grad():
        x = s[:, 100 : 100 + N][None]
        one = model(x)[0].double().numpy()
    np.testing.assert_allclose(scaler.inverse(one[:, None])[:, 0], u_lin[:, 100], rtol=0, atol=tol * span.max() * 10)


def test_scaled_linear_bias_by_hand():
    scaler = MinMaxScaler(np.array([10.0, -2.0]), np.array([14.0, 6.0]))
    h = np.array([[0.5, 0.7], [2.0, -0.5]])
    taps, bias = fir_as_scaled_linear(h, 6, scaler)
    np.testing.assert_allclose(bias, [10.0 * 0.2 / 4.0, -2.0 * 0.5 / 8.0])
    assert taps[0, 0, 5] == 0.5 and taps[0, 0, 4] == 0.7 and taps[0, 1].sum() == 0.0 and taps[1, 1, 5] == 2.0


def test_warm_start_validation_power_equals_linear_feedforward_residual():
    """Epoch-0 validation loss = the linear FF's residual power (scipy lfilter) on the same samples."""
    xy = twin(3000, seed=2, f=(31.0, 57.0))
    cfg = PatchMLPConfig(**TINY).__class__(**{**TINY, "horizon": 5})
    tcfg = ControlTrainConfig(epochs=0, chunk=256)
    res, fir = train_feedforward_neural(xy, TS, cfg, G, L, tcfg, taps=16, threads=1)
    assert res.model.cfg.horizon == L  # the command's dead time, whatever the forecaster's horizon
    h = res.history
    ws_split, n_val = h["split"], h["n_val_items"]
    resp_len = h["response_taps"]
    off = cfg.window - 1 + L + resp_len - 1
    ks = np.arange(ws_split + off, ws_split + off + n_val)
    assert ks[-1] == xy.shape[1] - 1  # validation items reach the last sample
    r = fir.residual(xy, G)[:, ks]
    want = np.mean(r**2, axis=1)
    np.testing.assert_allclose(h["init_val_power"], want, rtol=2e-4)
    # the warm start was fitted on the training part only
    np.testing.assert_allclose(fir.h, fit_feedforward(xy[:, : ws_split], G, L, 16, 1e-6).h, rtol=1e-9)


def test_chunk_loss_matches_explicit_residual():
    xy = twin(1200, seed=3)
    scaler = MinMaxScaler.fit(xy)
    torch.manual_seed(1)
    model = PatchMLP(PatchMLPConfig(**TINY)).double()
    resp = CausalResponse(impulse_response(G, 1e-12), dtype=torch.float64)
    layout = ItemLayout(model.cfg.window, L, resp.history)
    s = torch.from_numpy(scaler.transform(xy))
    j0, j1 = 17, 80
    with torch.no_grad():
        loss = float(chunk_loss(model, s, j0, j1, layout, resp, None))
        # explicit: command at every k from its own window (plain path), mirror by lfilter from rest
        N = model.cfg.window
        ks = np.arange(N - 1 + L, xy.shape[1])
        wins = torch.stack([s[:, k - L - N + 1 : k - L + 1] for k in ks])
        u = np.zeros((2, xy.shape[1]))
        u[:, ks] = model(wins).numpy().T
    from scipy.signal import lfilter

    from predictive_pointing.control.closed_loop import tf_coefficients

    b, a = tf_coefficients(G)
    m = lfilter(b, a, u, axis=-1)  # u = 0 before the first window: only valid far enough in
    k_items = np.arange(j0, j1) + layout.target_offset
    assert k_items.min() - resp.history >= N - 1 + L
    r = s.numpy()[:, k_items] - m[:, k_items]
    assert loss == pytest.approx(float(np.mean(r**2)), rel=1e-8)
    per_axis = evaluate_residual(model, s, j0, j1 - j0, layout, resp, None, block=23)
    np.testing.assert_allclose(per_axis, np.mean(r**2, axis=1), rtol=1e-8)


def test_control_aware_forecaster_lowers_the_closed_loop_residual():
    """From a random forecaster, training through T must cut the closed-loop residual on validation."""
    xy = twin(4000, seed=4, f=(19.0, 33.0))
    cfg = PatchMLPConfig(**{**TINY, "horizon": 5})
    torch.manual_seed(2)
    model = PatchMLP(cfg)
    scaler = MinMaxScaler.fit(xy)
    T = servo_loop(G, PIDGains(0.55, 0.23, 2.4e-4)).closed_loop()[0]
    res = train_control_forecaster(xy, TS, model, scaler, T, 5, 0, ControlTrainConfig(epochs=4, lr=1e-3, chunk=128),
                                   threads=1)
    h = res.history
    assert h["lag"] == 5 and h["best_epoch"] > 0
    assert h["best_val_loss"] < 0.5 * h["init_val_loss"]
    assert h["best_val_loss"] == min([h["init_val_loss"]] + h["val_loss"])


def test_robust_variant_trains_on_every_drawn_mirror():
    xy = twin(3000, seed=5)
    mirrors = [mirror_tf(f, z, TS) for f, z in ((185.0, 0.33), (215.0, 0.37))]
    res, fir = train_feedforward_neural(xy, TS, PatchMLPConfig(**TINY), mirrors, L,
                                        ControlTrainConfig(epochs=1, chunk=512), taps=8, threads=1)
    assert res.history["n_responses"] == 2
    # warm start is the robust LS: its mean residual power over the two mirrors on validation
    split, n_val, off = res.history["split"], res.history["n_val_items"], res.history["response_taps"] - 1 + 199 + L
    ks = np.arange(split + off, split + off + n_val)
    want = np.mean([np.mean(fir.residual(xy, g)[:, ks] ** 2, axis=1) for g in mirrors], axis=0)
    np.testing.assert_allclose(res.history["init_val_power"], want, rtol=2e-4)
    u = fir.command(xy)
    assert np.all(np.isfinite(mirror_filter(u, mirrors[0])))


def test_train_config_defaults_are_the_schemas():
    keys = {f: f"control_learning.{f}" for f in ControlTrainConfig.__dataclass_fields__}
    assert_schema_defaults(ControlTrainConfig, keys)


def test_keyword_defaults_are_the_schemas():
    run = {"progress", "provenance", "name"}
    assert_signature_defaults(train_through, {"threads": "model.threads"}, not_config={"progress", "provenance"})
    assert_signature_defaults(train_control_forecaster, {"threads": "model.threads",
                              "response_tol": "control_learning.response_tol"}, not_config=run)
    # taps: what stage train-control passes (control_learning.warm_taps)
    assert_signature_defaults(train_feedforward_neural, {"threads": "model.threads", "ridge": "control.feedforward.ridge",
                              "response_tol": "control_learning.response_tol", "taps": "control_learning.warm_taps"},
                              not_config=run)

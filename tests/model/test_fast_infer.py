"""Fast batch inference (FFT overlap-save) equals the model applied to every window."""

import numpy as np
import pytest
import torch

from predictive_pointing.model import PatchMLP
from predictive_pointing.model.fast_infer import FastBatchPredictor, predict_windows_fast

torch.set_num_threads(1)

SMALL = dict(window=40, patch=8, d_model=12, hidden=(24, 10), horizon=3)


def direct(model, scaled):
    """Reference: model(x) on every unfolded window (float64 copy of the model)."""
    m64 = PatchMLP(model.cfg).double()
    m64.load_state_dict({k: v.double() for k, v in model.state_dict().items()})
    x = torch.from_numpy(np.asarray(scaled, dtype=np.float64)).unfold(1, model.cfg.window, 1).permute(1, 0, 2)
    with torch.no_grad():
        return m64(x).T.numpy()


def series(n, seed=0):
    rng = np.random.default_rng(seed)
    s = np.cumsum(rng.standard_normal((2, n)), axis=1)
    s = (s - s.min(axis=1, keepdims=True)) / np.ptp(s, axis=1, keepdims=True)
    return s.astype(np.float32)


def close(a, b):
    scale = max(1.0, float(np.abs(b).max()))
    np.testing.assert_allclose(a, b, rtol=0, atol=2e-5 * scale)


@pytest.mark.parametrize("n, block", [(40, None), (41, 7), (300, None), (301, 16), (517, 100), (1000, 1)])
def test_small_model_equals_direct(n, block):
    torch.manual_seed(1)
    model = PatchMLP(**SMALL)
    s = series(n)
    out = predict_windows_fast(model, s, block=block)
    assert out.shape == (2, n - SMALL["window"] + 1)
    assert out.dtype == np.float32
    close(out, direct(model, s))


def test_series_shorter_than_window_is_empty():
    model = PatchMLP(**SMALL)
    assert predict_windows_fast(model, series(39)).shape == (2, 0)


def test_paper_model_equals_direct_and_plain():
    torch.manual_seed(0)
    model = PatchMLP()  # 2000 taps, 512 filters
    s = series(2600, seed=3)
    ref = direct(model, s)
    close(predict_windows_fast(model, s), ref)  # one block (short series)
    close(predict_windows_fast(model, s, block=150), ref)  # 601 windows = 4 blocks + a partial one
    try:
        from predictive_pointing.model.infer import predict_windows_plain
    except ImportError:  # pragma: no cover - plain path written by another developer
        return
    close(predict_windows_fast(model, s, block=256), predict_windows_plain(model, s))


def test_predictor_reusable_and_leaves_model_mode():
    torch.manual_seed(2)
    model = PatchMLP(**SMALL)
    model.train()
    fp = FastBatchPredictor(model, block=50)
    a, b = series(200, 1), series(333, 2)
    close(fp(a), direct(model, a))
    close(fp(b), direct(model, b))
    assert model.training
    with pytest.raises(ValueError):
        fp(np.zeros((3, 100), np.float32))


def _every_unit(model):
    """:func:`fast_infer.live_units` as if no unit were dead (the unpruned reference path)."""
    linears = [layer for layer in model.mlp if isinstance(layer, torch.nn.Linear)]
    return [torch.arange(layer.out_features) for layer in linears[:-1]]


def test_linear_init_keeps_only_the_carriers_with_the_same_bits(monkeypatch):
    from predictive_pointing.model import fast_infer
    from predictive_pointing.model.patch_mlp import init_linear_forecast

    torch.manual_seed(4)
    model = PatchMLP(**SMALL)
    rng = np.random.default_rng(4)
    init_linear_forecast(model, rng.standard_normal((2, 2, SMALL["window"])) / SMALL["window"], rng.standard_normal(2))
    live = fast_infer.live_units(model)
    assert [u.tolist() for u in live] == [[0, 1, 2, 3], [0, 1, 2, 3]]  # the +-f carriers of both axes
    s = series(700, seed=5)
    pruned = FastBatchPredictor(model, block=128)
    assert pruned.units.tolist() == [0, 1, 2, 3] and pruned.a_conj_f.shape[1] == 4
    out = pruned(s)
    monkeypatch.setattr(fast_infer, "live_units", _every_unit)
    full = FastBatchPredictor(model, block=128)
    assert full.a_conj_f.shape[1] == SMALL["hidden"][0]
    np.testing.assert_array_equal(out, full(s))  # the same numbers to the bit
    close(out, direct(model, s))


def test_a_random_model_has_no_dead_unit():
    from predictive_pointing.model.fast_infer import live_units

    torch.manual_seed(5)
    model = PatchMLP(**SMALL)
    assert [len(u) for u in live_units(model)] == list(SMALL["hidden"])


def test_dead_units_are_left_out_and_change_nothing():
    from predictive_pointing.model.fast_infer import live_units

    torch.manual_seed(6)
    model = PatchMLP(**SMALL)
    with torch.no_grad():
        model.mlp[4].weight[:, [1, 5, 7]] = 0.0  # second-layer units 1, 5, 7 reach no output
        model.mlp[2].weight[:, [0, 3]] = 0.0  # first-layer units 0, 3 reach no second-layer unit
        model.mlp[2].weight[[2, 4], 9] = 1.0  # unit 9 reaches only 2 and 4 (live)
        model.mlp[2].weight[:, 11] = 0.0
        model.mlp[2].weight[1, 11] = 1.0  # unit 11 reaches only 1, which is dead: dead too
    live = live_units(model)
    assert live[1].tolist() == [u for u in range(10) if u not in (1, 5, 7)]
    assert live[0].tolist() == [u for u in range(24) if u not in (0, 3, 11)]
    s = series(400, seed=7)
    out = FastBatchPredictor(model, block=64)(s)
    close(out, direct(model, s))


def test_building_the_pruned_predictor_leaves_the_model_and_the_random_generator_alone():
    from predictive_pointing.model.patch_mlp import init_linear_forecast

    torch.manual_seed(7)
    model = PatchMLP(**SMALL)
    init_linear_forecast(model, np.full((2, 2, SMALL["window"]), 0.01), np.zeros(2))
    model.train()
    state = torch.random.get_rng_state()
    fp = FastBatchPredictor(model, block=64)
    assert torch.equal(torch.random.get_rng_state(), state)  # no layer was initialised at random
    assert fp.units.tolist() == [0, 1, 2, 3]
    assert all(m.training for m in model.modules())  # not one of its layers switched to eval


def test_a_model_without_a_live_unit_forecasts_its_output_bias():
    torch.manual_seed(8)
    model = PatchMLP(**SMALL)
    with torch.no_grad():
        model.mlp[4].weight.zero_()
        model.mlp[4].bias.copy_(torch.tensor([0.25, -0.5]))
    out = FastBatchPredictor(model, block=64)(series(200, seed=9))
    np.testing.assert_array_equal(out, np.broadcast_to(np.array([[0.25], [-0.5]], np.float32), out.shape))


def test_streaming_on_the_warm_start_equals_the_unpruned_stream(monkeypatch):
    from predictive_pointing.model import fast_infer
    from predictive_pointing.model.patch_mlp import MinMaxScaler, init_linear_forecast
    from predictive_pointing.model.streaming import StreamingPredictor

    torch.manual_seed(10)
    model = PatchMLP(**SMALL)
    rng = np.random.default_rng(10)
    init_linear_forecast(model, rng.standard_normal((2, 2, SMALL["window"])) / SMALL["window"], rng.standard_normal(2))
    xy = np.cumsum(rng.standard_normal((2, 600)), axis=1)
    scaler = MinMaxScaler.fit(xy)
    pruned = StreamingPredictor(model, scaler, direct_taps=8, fft_from=16)
    assert pruned.h1 == 4
    out = pruned.predict_series(xy)
    monkeypatch.setattr(fast_infer, "live_units", _every_unit)
    full = StreamingPredictor(model, scaler, direct_taps=8, fft_from=16)
    assert full.h1 == SMALL["hidden"][0]
    ref = full.predict_series(xy)
    ok = np.isfinite(ref)
    assert np.array_equal(ok, np.isfinite(out)) and ok.sum() > 500
    np.testing.assert_allclose(out[ok], ref[ok], rtol=0, atol=1e-5 * np.abs(ref[ok]).max())

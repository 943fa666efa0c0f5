"""Patch-MLP forecaster: alignment of window outputs, warm-up, no look-ahead, checkpoints."""

import numpy as np
import pytest
import torch

from predictive_pointing.errors import ConfigError
from predictive_pointing.forecast.patchmlp_forecaster import PatchMLPForecaster
from predictive_pointing.model.checkpoint import save_checkpoint
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig

torch.set_num_threads(1)
TINY = dict(window=200, patch=20, d_model=16, hidden=(32, 16), horizon=5)


def _forecaster():
    torch.manual_seed(0)
    m = PatchMLP(PatchMLPConfig(**TINY))
    return PatchMLPForecaster(m, MinMaxScaler([-1.0, 2.0], [1.0, 4.0]), horizon=5, method="plain")


def _xy(n=400):
    rng = np.random.default_rng(0)
    return np.vstack([rng.uniform(-1, 1, n), rng.uniform(2, 4, n)])


def test_alignment_and_warmup():
    f = _forecaster()
    xy = _xy()
    out = f.predict(xy)
    assert out.shape == xy.shape and f.warmup == 204
    assert np.all(np.isnan(out[:, :204])) and np.all(np.isfinite(out[:, 204:]))
    j = 17  # window starting at j forecasts sample j + N - 1 + horizon
    win = f.scaler.transform(xy[:, j : j + 200]).astype(np.float32)
    with torch.no_grad():
        s = f.model(torch.from_numpy(win[None])).numpy().T.astype(np.float64)  # (2, 1)
    np.testing.assert_allclose(out[:, j + 204], f.scaler.inverse(s)[:, 0], rtol=1e-5, atol=1e-6)
    assert np.all(np.isnan(f.predict(xy[:, :204])))
    assert np.isfinite(f.predict(xy[:, :205])[:, 204]).all()


def test_no_look_ahead():
    f = _forecaster()
    xy = _xy()
    base = f.predict(xy)
    for cut in (210, 300, 399):
        alt = xy.copy()
        alt[:, cut:] = 5.0
        np.testing.assert_allclose(f.predict(alt)[:, : cut + 5], base[:, : cut + 5], rtol=1e-6, atol=1e-6)


def test_from_checkpoint_and_errors(tmp_path):
    f = _forecaster()
    save_checkpoint(tmp_path / "p.pt", f.model, f.scaler, 1e-3)
    g = PatchMLPForecaster.from_checkpoint(tmp_path / "p.pt", method="plain")
    xy = _xy(300)
    np.testing.assert_array_equal(g.predict(xy), f.predict(xy))
    assert g.ts == 1e-3
    with pytest.raises(ConfigError):
        PatchMLPForecaster.from_checkpoint(tmp_path / "p.pt", horizon=3)
    with pytest.raises(ConfigError):
        PatchMLPForecaster(f.model, f.scaler, horizon=5, method="magic")


def test_fast_method_matches_plain():
    pytest.importorskip("predictive_pointing.model.fast_infer")
    f = _forecaster()
    g = PatchMLPForecaster(f.model, f.scaler, horizon=5, method="fast")
    xy = _xy(600)
    a, b = f.predict(xy), g.predict(xy)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(b[:, 204:], a[:, 204:], rtol=1e-4, atol=1e-4)


def test_fast_predictor_is_kept_across_series_and_dropped_with_the_model():
    pytest.importorskip("predictive_pointing.model.fast_infer")
    from predictive_pointing.model.fast_infer import predict_windows_fast

    f = _forecaster()
    g = PatchMLPForecaster(f.model, f.scaler, horizon=5, method="fast")
    a = g.predict(_xy(600))
    first = g._fast[1]
    b = g.predict(_xy(600) * 0.5)
    assert g._fast[1] is first  # same model and FFT size: the filter spectra are reused
    scaled = g.scaler.transform((_xy(600) * 0.5)[:, :-5]).astype(np.float32)
    np.testing.assert_array_equal(g.predict_scaled_windows(scaled), predict_windows_fast(g.model, scaled))
    assert not np.array_equal(a, b)
    g.model = _forecaster().model  # another model: another predictor
    g.predict(_xy(600))
    assert g._fast[1] is not first

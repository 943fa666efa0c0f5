"""The Patch-MLP as ONNX with the scaler folded in equals torch on real windows (onnxruntime)."""

import numpy as np
import pytest
import torch

from predictive_pointing.deploy import onnx_export
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP

torch.set_num_threads(1)


def test_folded_onnx_equals_torch(tmp_path):
    torch.manual_seed(0)
    model = PatchMLP(window=64, patch=8, d_model=8, hidden=(16, 8), horizon=5).eval()
    rng = np.random.default_rng(0)
    xy = np.vstack([500 + np.cumsum(rng.normal(size=3000)) * 0.1, -40 + rng.normal(size=3000)])
    scaler = MinMaxScaler.fit(xy)
    path = onnx_export.export_patchmlp_onnx(model, scaler, tmp_path / "m.onnx")
    windows = onnx_export.real_windows(xy, 64, 1000)
    assert windows.shape == (1000, 2, 64)
    check = onnx_export.check_onnx(path, model, scaler, windows)
    assert check["windows"] == 1000
    assert check["max_rel_normwise"] < 1e-5 and check["max_rel_scaled_range"] < 1e-5
    # the folded torch module is the package's path (scale, model, inverse)
    with torch.no_grad():
        folded = onnx_export.folded_module(model, scaler)(torch.from_numpy(windows[:3])).numpy()
    z = scaler.transform(windows[0])[None].astype(np.float32)
    with torch.no_grad():
        ref = model(torch.from_numpy(z)).numpy()[0] * (scaler.hi - scaler.lo) + scaler.lo
    np.testing.assert_allclose(folded[0], ref, rtol=1e-12)


def test_too_short_series():
    from predictive_pointing.errors import CheckpointError

    with pytest.raises(CheckpointError, match="no window"):
        onnx_export.real_windows(np.zeros((2, 10)), 64)

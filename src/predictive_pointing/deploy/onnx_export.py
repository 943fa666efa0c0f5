"""The Patch-MLP as ONNX, with its min-max scaler folded in, checked against torch with onnxruntime.

The exported graph takes a raw window ``(B, 2, N)`` float64 in physical units (oldest sample
first) and returns the forecast ``(B, 2)`` float64 of the sample ``horizon`` after the window's
end in the same units: ``(x - lo) / (hi - lo)`` in float64, cast to float32, the Patch-MLP in
float32, cast back, ``* (hi - lo) + lo`` in float64: exactly the precision of the package's own
path (the scaling in float32 alone would cost ~1e-5 of the range on a beam far from its origin).
A real-time computer that runs ONNX needs nothing else.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CheckpointError
from ..io import atomic_path

#: ONNX opset of the exported graphs
OPSET = 17
INPUT = "window"
OUTPUT = "forecast"


def folded_module(model, scaler):
    """``torch.nn.Module``: raw window -> raw forecast (the scaler inside)."""
    import torch

    class Folded(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.model = model
            lo = torch.tensor(np.asarray(scaler.lo, dtype=np.float64))
            span = torch.tensor(np.asarray(scaler.hi - scaler.lo, dtype=np.float64))
            self.register_buffer("lo_w", lo.reshape(1, -1, 1))
            self.register_buffer("span_w", span.reshape(1, -1, 1))
            self.register_buffer("lo_o", lo.reshape(1, -1))
            self.register_buffer("span_o", span.reshape(1, -1))

        def forward(self, x):
            z = ((x - self.lo_w) / self.span_w).to(torch.float32)
            return self.model(z).to(torch.float64) * self.span_o + self.lo_o

    return Folded().eval()


def export_patchmlp_onnx(model, scaler, path: str | Path) -> Path:
    """Write the folded Patch-MLP to ``path`` (atomic; dynamic batch axis)."""
    import torch

    module = folded_module(model.eval(), scaler)
    n = model.cfg.window
    example = torch.from_numpy(np.tile(np.asarray(scaler.lo, dtype=np.float64)[None, :, None], (1, 1, n)))
    import warnings

    path = Path(path)
    with atomic_path(path) as tmp, torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's notes on the shape check, the exporter's deprecation
        torch.onnx.export(module, (example,), str(tmp), input_names=[INPUT], output_names=[OUTPUT],
                          dynamic_axes={INPUT: {0: "batch"}, OUTPUT: {0: "batch"}}, opset_version=OPSET,
                          dynamo=False)
    import onnx

    onnx.checker.check_model(str(path))
    return path


def real_windows(xy: np.ndarray, window: int, count: int = 1000) -> np.ndarray:
    """``count`` windows ``(count, 2, window)`` spread evenly over a recorded series ``(2, n)``."""
    xy = np.asarray(xy, dtype=np.float64)
    n = xy.shape[1]
    if n < window:
        raise CheckpointError(f"ONNX check: a series of {n} samples has no window of {window}")
    starts = np.unique(np.linspace(0, n - window, count).round().astype(int))
    return np.stack([xy[:, s : s + window] for s in starts])


def check_onnx(path: str | Path, model, scaler, windows: np.ndarray) -> dict:
    """onnxruntime on ``windows (B, 2, N)`` (raw) vs the package's torch path (float64 scaling,
    float32 model, float64 inverse): max absolute error, max relative error (elementwise, physical
    units; near a zero crossing it says little), the normwise relative error ``max |diff| / max |torch|``
    per axis (the criterion), and the max error over the forecast's range in scaled units."""
    import onnxruntime as ort
    import torch

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    onnx_out = sess.run(None, {INPUT: np.ascontiguousarray(windows, dtype=np.float64)})[0].astype(np.float64)
    lo, span = scaler.lo, scaler.hi - scaler.lo
    scaled = ((windows - lo[None, :, None]) / span[None, :, None]).astype(np.float32)
    with torch.no_grad():
        ts = model.eval()(torch.from_numpy(scaled)).numpy().astype(np.float64)
    torch_out = ts * span + lo
    diff = np.abs(onnx_out - torch_out)
    return {
        "windows": int(windows.shape[0]),
        "max_abs": float(diff.max()),
        "max_rel": float(np.max(diff / np.maximum(np.abs(torch_out), np.finfo(float).tiny))),
        "max_rel_normwise": float(np.max(diff.max(axis=0) / np.abs(torch_out).max(axis=0))),
        "max_rel_scaled_range": float(np.max(np.abs(onnx_out - torch_out) / span) / max(float(np.ptp(ts)), 1e-30)),
    }

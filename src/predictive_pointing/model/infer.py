"""Plain batch inference: every sliding window of a series through ``model(x)``.

This is the reference path (the fast one, FFT overlap-save, is ``fast_infer.py``).
Windows are views of the series (``unfold``), gathered ``batch`` at a time, so memory
stays bounded (about 80 MB per 2048-window block for the paper's model) whatever the
series length.
"""

from __future__ import annotations

import numpy as np
import torch

from .patch_mlp import PatchMLP


def predict_windows_plain(model: PatchMLP, scaled: np.ndarray, batch: int = 2048) -> np.ndarray:
    """Model output for every full window of ``scaled (C, n)``.

    Returns ``(C, n - N + 1)`` (model dtype, float32 normally): column ``j`` is the output
    for the window ``scaled[:, j:j+N]``, i.e. the scaled forecast of sample
    ``j + N - 1 + horizon``. Empty ``(C, 0)`` when ``n < N``.
    """
    cfg = model.cfg
    n_taps = cfg.window
    param = next(model.parameters())
    scaled = np.asarray(scaled)
    if scaled.ndim != 2 or scaled.shape[0] != cfg.channels:
        raise ValueError(f"expected a ({cfg.channels}, n) series, got shape {scaled.shape}")
    n_win = scaled.shape[1] - n_taps + 1
    dtype = param.dtype
    np_dtype = torch.empty((), dtype=dtype).numpy().dtype
    if n_win <= 0:
        return np.zeros((cfg.channels, 0), dtype=np_dtype)
    series = torch.from_numpy(np.ascontiguousarray(scaled, dtype=np_dtype))  # (C, n)
    views = series.unfold(1, n_taps, 1)  # (C, n_win, N), a view: no copy
    out = np.empty((cfg.channels, n_win), dtype=np_dtype)
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            for b0 in range(0, n_win, batch):
                b1 = min(b0 + batch, n_win)
                x = views[:, b0:b1].permute(1, 0, 2).to(param.device)  # (B, C, N)
                out[:, b0:b1] = model(x).T.cpu().numpy()  # (B, C) -> (C, B)
    finally:
        model.train(was_training)
    return out

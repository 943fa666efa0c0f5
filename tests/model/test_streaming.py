"""Streaming predictor: one sample in, one forecast out, equal to the batch path."""

import numpy as np
import pytest
import torch

from predictive_pointing.model import PatchMLP
from predictive_pointing.model.fast_infer import predict_windows_fast
from predictive_pointing.model.patch_mlp import MinMaxScaler
from predictive_pointing.model.streaming import (
    PlainStreamingPredictor,
    StreamingPredictor,
    limit_blas_threads,
    timed_stream,
)

torch.set_num_threads(1)
limit_blas_threads(1)

TINY = dict(window=48, patch=8, d_model=6, hidden=(20, 7), horizon=4)


def physical_series(n, seed=0):
    rng = np.random.default_rng(seed)
    xy = np.cumsum(rng.standard_normal((2, n)), axis=1) * np.array([[3.0], [0.5]]) + np.array([[10.0], [-4.0]])
    return xy


def batch_reference(model, scaler, xy):
    """Batch path in physical units, aligned with push(): column k <-> window ending at k."""
    n_taps = model.cfg.window
    out = np.full(xy.shape, np.nan)
    w = predict_windows_fast(model, scaler.transform(xy).astype(np.float32))
    out[:, n_taps - 1 :] = scaler.inverse(w.astype(np.float64))
    return out


def check(stream, ref, scaler, n_taps):
    assert stream.shape == ref.shape
    assert np.all(np.isnan(stream[:, : n_taps - 1]))
    assert np.all(np.isfinite(stream[:, n_taps - 1 :]))
    span = (scaler.hi - scaler.lo)[:, None]
    err = np.abs(stream[:, n_taps - 1 :] - ref[:, n_taps - 1 :]) / span  # in scaled units
    assert err.max() < 5e-5


@pytest.mark.parametrize("direct_taps, fft_from", [(1, 64), (3, 2), (4, 1000), (16, 4), (48, 64), (100, 64)])
def test_tiny_model_equals_batch(direct_taps, fft_from):
    torch.manual_seed(0)
    model = PatchMLP(**TINY)
    xy = physical_series(700)
    scaler = MinMaxScaler.fit(xy[:, :300])  # forecasts also outside the training range
    sp = StreamingPredictor(model, scaler, horizon=TINY["horizon"], direct_taps=direct_taps, fft_from=fft_from, rows=5)
    ref = batch_reference(model, scaler, xy)
    check(sp.predict_series(xy), ref, scaler, TINY["window"])
    # a second series restarts from a fresh state
    xy2 = physical_series(230, seed=5)
    check(sp.predict_series(xy2), batch_reference(model, scaler, xy2), scaler, TINY["window"])


def test_push_without_background_is_still_exact():
    torch.manual_seed(1)
    model = PatchMLP(**TINY)
    xy = physical_series(400, seed=2)
    scaler = MinMaxScaler.fit(xy)
    sp = StreamingPredictor(model, scaler, direct_taps=2, fft_from=4, rows=4)
    out = np.array([sp.push(x, y) for x, y in xy.T]).T  # background() never called explicitly
    check(out, batch_reference(model, scaler, xy), scaler, TINY["window"])


def test_nan_before_first_full_window_then_forecast():
    model = PatchMLP(**TINY)
    xy = physical_series(60)
    sp = StreamingPredictor(model, MinMaxScaler.fit(xy))
    for k in range(TINY["window"] - 1):
        f = sp.push(*xy[:, k])
        assert f.shape == (2,) and np.all(np.isnan(f))
        sp.background()
    f = sp.push(*xy[:, TINY["window"] - 1])
    assert np.all(np.isfinite(f))


def test_paper_model_few_thousand_samples():
    torch.manual_seed(0)
    model = PatchMLP()  # 512 filters x 2 channels x 2000 taps
    xy = physical_series(3100, seed=7)
    scaler = MinMaxScaler.fit(xy)
    ref = batch_reference(model, scaler, xy)
    check(StreamingPredictor(model, scaler, horizon=5).predict_series(xy), ref, scaler, 2000)
    plain = PlainStreamingPredictor(model, scaler, backend="numpy")
    check(plain.predict_series(xy[:, :2300]), ref[:, :2300], scaler, 2000)


@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_plain_reference_and_timed_stream(backend):
    torch.manual_seed(3)
    model = PatchMLP(**TINY)
    xy = physical_series(300, seed=4)
    scaler = MinMaxScaler.fit(xy)
    ref = batch_reference(model, scaler, xy)
    plain = PlainStreamingPredictor(model, scaler, backend=backend)
    check(plain.predict_series(xy), ref, scaler, TINY["window"])
    res = timed_stream(StreamingPredictor(model, scaler), xy)
    check(res["forecast"], ref, scaler, TINY["window"])
    assert res["latency_s"].shape == (300,) and np.all(res["compute_s"] >= res["latency_s"])


def test_wrong_horizon_rejected():
    model = PatchMLP(**TINY)
    with pytest.raises(ValueError):
        StreamingPredictor(model, MinMaxScaler(np.zeros(2), np.ones(2)), horizon=5)


def _tasks_per_sample(sp, xy):
    """Stream ``xy`` and count the background tasks each sample runs."""
    counts, run = [], sp._task

    def task(job):
        counts[-1] += 1
        run(job)

    sp._task = task
    sp.reset()
    for x, y in xy.T:
        counts.append(0)
        sp.push(x, y)
        sp.background()
    return np.array(counts)


def test_paper_model_schedule_is_even_and_exact():
    """The levels' blocks all start on the same samples (power-of-two block sizes); the
    scheduler spreads them so that no sample runs more than two tasks, and the forecasts
    still equal the batch path's (every block done before its outputs are due)."""
    torch.manual_seed(1)
    model = PatchMLP()
    sp = StreamingPredictor(model, MinMaxScaler(np.full(2, -50.0), np.full(2, 50.0)))
    xy = physical_series(2000 + 2048, seed=2)
    counts = _tasks_per_sample(sp, xy)[2000:]  # steady state: every level running
    assert counts.max() <= 2
    # the average is what the levels need: sum of tasks per block / block size
    assert counts.mean() == pytest.approx(sum(lv.n_tasks / lv.bs for lv in sp.levels), rel=0.05)
    ref = batch_reference(model, MinMaxScaler(np.full(2, -50.0), np.full(2, 50.0)), xy)
    check(sp.predict_series(xy), ref, MinMaxScaler(np.full(2, -50.0), np.full(2, 50.0)), 2000)


def test_matmul_levels_split_into_even_tasks():
    torch.manual_seed(1)
    sp = StreamingPredictor(PatchMLP(), MinMaxScaler(np.zeros(2), np.ones(2)), direct_taps=16, fft_from=64)
    mm = [lv for lv in sp.levels if not lv.use_fft]
    assert [lv.lo for lv in mm] == [16, 32, 64]
    # taps [64, 128), blocks of 32 outputs: 32 x 128 x 512 multiply-adds in three tasks
    assert mm[-1].n_tasks == 3 and sum(w.shape[1] for w in mm[-1].wt) == 512


def test_rate_margin_below_one_rejected():
    with pytest.raises(ValueError, match="rate_margin"):
        StreamingPredictor(PatchMLP(**TINY), MinMaxScaler(np.zeros(2), np.ones(2)), rate_margin=0.5)


@pytest.mark.parametrize("cls", [StreamingPredictor, PlainStreamingPredictor])
def test_an_invalid_frame_is_bridged_not_written_into_the_window(cls):
    """Dropped frames (NaN) and flagged ones: the window gets the forecast made horizon samples earlier
    (the last valid frame before any forecast exists), so the series equals one with those values put in."""
    torch.manual_seed(0)
    model = PatchMLP(**TINY)
    xy = physical_series(400)
    scaler = MinMaxScaler.fit(xy[:, :300])
    h = TINY["horizon"]
    bad = [10, 11, 100, 101, 102, 103, 104, 105, 250]  # before a full window, a 6-frame blackout, one frame
    sp = cls(model, scaler, horizon=h)
    sp.reset()
    out = np.empty(xy.shape)
    for k in range(xy.shape[1]):
        if k == 250:
            out[:, k] = sp.push(float(xy[0, k]) + 1e3, float(xy[1, k]), valid=False)  # an absurd, flagged frame
        elif k in bad:
            out[:, k] = sp.push(float("nan"), float("nan"))
        else:
            out[:, k] = sp.push(float(xy[0, k]), float(xy[1, k]))
        sp.background()
    assert np.all(np.isfinite(out[:, TINY["window"] - 1:]))
    filled = xy.copy()
    last = None
    for k in range(xy.shape[1]):
        if k in bad:
            f = out[:, k - h] if k - h >= 0 else np.full(2, np.nan)
            filled[:, k] = f if np.all(np.isfinite(f)) else last
        else:
            last = xy[:, k].copy()
    np.testing.assert_array_equal(cls(model, scaler, horizon=h).predict_series(filled), out)

"""Control-aware feedforward: exact linear model, causality, a known answer, sensitivity table."""

import numpy as np
import pytest

from predictive_pointing.control.closed_loop import servo_loop
from predictive_pointing.control.feedforward import (
    FeedforwardFIR,
    feedforward_sensitivity,
    fit_feedforward,
    mirror_filter,
)
from predictive_pointing.control.mirror import mirror_tf
from predictive_pointing.control.pid import PIDGains
from predictive_pointing.control.timing import TimingModel
from predictive_pointing.errors import CheckpointError, ConfigError

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)

TS = 0.244e-3
G = mirror_tf(200.0, 0.35, TS)
L = TimingModel(TS).latency_samples  # 4


def sines(n, seed=0, noise=0.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    xy = np.vstack([300 + 2 * np.sin(2 * np.pi * 23 * t + 0.3), -40 + 1.5 * np.sin(2 * np.pi * 41 * t + 1.0)])
    return xy + noise * rng.normal(size=xy.shape)


def rms(r):
    return np.sqrt(np.mean((r - r.mean(axis=-1, keepdims=True)) ** 2, axis=-1))


def test_pure_sinusoid_is_cancelled_far_below_the_pid():
    xy = sines(8000)
    ff = fit_feedforward(xy, G, L, taps=8, ridge=1e-10)
    res = ff.residual(xy, G)[:, 500:]
    loop = servo_loop(G, PIDGains(0.3, 1.5, 1.5e-3))
    m, _ = loop.simulate(TimingModel(TS).delayed(xy))
    pid_rms = rms((xy - m)[:, 500:])
    assert np.all(rms(res) < 1e-3 * pid_rms)
    assert np.all(rms(res) < 1e-4 * rms(xy))
    assert np.abs(res.mean(axis=1)).max() < 1e-3  # DC tracked too (FIR DC gain ~ 1)


def test_mirror_of_command_is_the_linear_model():
    xy = sines(600, noise=0.1)
    ff = FeedforwardFIR(h=np.random.default_rng(1).normal(size=(2, 5)), L=L, ts=TS)
    m = ff.mirror(xy, G)
    gd = mirror_filter(xy, G)
    n = xy.shape[1]
    by_hand = np.zeros_like(xy)
    for k in range(n):
        for j in range(5):
            by_hand[:, k] += ff.h[:, j] * gd[:, max(k - L - j, 0)]
    np.testing.assert_allclose(m, by_hand, rtol=1e-10, atol=1e-9)


def test_command_is_causal_with_dead_time():
    xy = sines(300)
    ff = FeedforwardFIR(h=np.ones((2, 3)), L=L, ts=TS)
    bumped = xy.copy()
    bumped[:, 150] += 1.0
    du = ff.command(bumped) - ff.command(xy)
    assert np.all(du[:, : 150 + L] == 0.0)
    np.testing.assert_allclose(du[:, 150 + L : 150 + L + 3], 1.0)


def test_save_load(tmp_path):
    ff = fit_feedforward(sines(3000, noise=0.05), G, L, taps=16, ridge=1e-6)
    ff.f_hz, ff.zeta = 200.0, 0.35
    path = tmp_path / "ff.npz"
    ff.save(path)
    back = FeedforwardFIR.load(path)
    np.testing.assert_array_equal(back.h, ff.h)
    assert (back.L, back.ts, back.taps, back.f_hz) == (L, TS, 16, 200.0)
    (tmp_path / "bad.npz").write_bytes(b"nope")
    with pytest.raises(CheckpointError):
        FeedforwardFIR.load(tmp_path / "bad.npz")


def test_bad_arguments():
    with pytest.raises(ConfigError):
        fit_feedforward(sines(100), G, L, taps=64)  # too short
    with pytest.raises(ConfigError):
        fit_feedforward(sines(1000), G, L, taps=0)


def test_sensitivity_table():
    xy = sines(10000, noise=0.05)
    tab = feedforward_sensitivity(xy[:, :8000], xy[:, 8000:], 200.0, 0.35, TS, L, taps=16, ridge=1e-8,
                                  mismatch_pct=[-10, 10])
    assert list(tab.columns) == ["f_error_pct", "zeta_error_pct", "f_model_hz", "zeta_model",
                                 "rms_x", "rms_y", "rms_ratio_x", "rms_ratio_y"]
    pairs = list(zip(tab["f_error_pct"], tab["zeta_error_pct"]))
    assert pairs == [(0, 0), (-10, 0), (10, 0), (0, -10), (0, 10), (-10, -10), (10, 10)]
    assert tab.loc[0, "rms_ratio_x"] == 1.0 and tab.loc[0, "rms_ratio_y"] == 1.0
    assert tab["f_model_hz"].tolist()[1:3] == pytest.approx([180.0, 220.0])
    # a 10 % frequency error on a pure sine + noise degrades the cancellation
    assert tab.loc[1:2, ["rms_ratio_x", "rms_ratio_y"]].to_numpy().min() > 1.0


def test_ridge_solve_matches_augmented_lstsq():
    from predictive_pointing.control.feedforward import _regressors, _ridge_solve

    xy = sines(3000, noise=0.3)
    phi = np.ascontiguousarray(_regressors(mirror_filter(xy, G)[0], L, 12)[40:])
    y = xy[0, 40:]
    lam = 1e-3 * np.sum((phi - phi.mean(axis=0)) ** 2) / 12
    ref = np.linalg.lstsq(np.vstack([phi, np.sqrt(lam) * np.eye(12)]), np.concatenate([y, np.zeros(12)]),
                          rcond=None)[0]
    np.testing.assert_allclose(_ridge_solve(phi, y, 1e-3), ref, rtol=1e-6, atol=1e-8)
    lag = _regressors(np.arange(10.0), 2, 3)
    np.testing.assert_array_equal(lag[5], [3.0, 2.0, 1.0])
    np.testing.assert_array_equal(lag[0], [0.0, 0.0, 0.0])


def test_keyword_defaults_are_the_schemas():
    """One home per default: the fit's taps and ridge, the sensitivity's mismatches, are control.feedforward's."""
    ff = {"taps": "control.feedforward.taps", "ridge": "control.feedforward.ridge"}
    assert_signature_defaults(fit_feedforward, ff, not_config={"skip"})
    assert_signature_defaults(feedforward_sensitivity, {**ff, "mismatch_pct": "control.feedforward.mismatch_pct"})

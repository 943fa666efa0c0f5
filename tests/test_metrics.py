"""Metrics, gains and tables against known answers."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing import metrics
from predictive_pointing.errors import DataError

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)


def test_sine_rms_and_p2v():
    t = np.arange(100_000) * 1e-4
    a = 3.0
    x = a * np.sin(2 * np.pi * 10.0 * t)  # whole number of periods
    assert metrics.rms(x) == pytest.approx(a / np.sqrt(2), rel=1e-6)
    assert metrics.p2v(x) == pytest.approx(2 * a, rel=1e-6)


def test_rms_removes_the_mean_and_handles_two_axes():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2, 10_000))
    shifted = x + np.array([[100.0], [-5.0]])
    np.testing.assert_allclose(metrics.rms(shifted), metrics.rms(x), rtol=1e-10)
    np.testing.assert_allclose(metrics.rms(x), x.std(axis=1), rtol=1e-12)
    np.testing.assert_allclose(metrics.p2v(shifted), np.ptp(x, axis=1), rtol=1e-10)


def test_gaussian_fwhm():
    rng = np.random.default_rng(1)
    sigma = 2.5
    x = rng.normal(0.0, sigma, size=2_000_000)
    assert metrics.fwhm(x, bins=200) == pytest.approx(2 * np.sqrt(2 * np.log(2)) * sigma, rel=0.02)


def test_fwhm_triangle_exact_and_constant():
    # histogram of a symmetric triangular density: FWHM = half the base
    rng = np.random.default_rng(2)
    x = rng.triangular(-1.0, 0.0, 1.0, size=2_000_000)
    assert metrics.fwhm(x, bins=100) == pytest.approx(1.0, rel=0.02)
    assert metrics.fwhm(np.ones(100)) == 0.0
    # two axes at once, scale equivariance
    two = np.vstack([x[:200_000], 3 * x[:200_000]])
    f = metrics.fwhm(two, bins=100)
    assert f.shape == (2,)
    assert f[1] == pytest.approx(3 * f[0], rel=1e-9)


def test_gains_and_reduction_formula():
    orig = np.array([0.0, 2.0, -2.0, 0.0, 4.0, -4.0] * 1000)
    g = metrics.gains(0.5 * orig, orig, fwhm_bins=50)
    assert g["g_rms"] == pytest.approx(0.5)
    assert g["g_p2v"] == pytest.approx(0.5)
    # paper eq.: G_PID = 0.5, G_MLP = 0.4 -> (0.5 - 0.4) / 0.5 * 100 = 20 %
    assert metrics.reduction_pct(0.5, 0.4) == pytest.approx(20.0)
    assert metrics.reduction_pct(0.8, 0.88) == pytest.approx(-10.0)
    np.testing.assert_allclose(metrics.reduction_pct([1.0, 0.5], [0.5, 0.5]), [50.0, 0.0])


def test_metric_rows_use_the_same_samples():
    n = 1000
    raw = np.zeros((2, n))
    raw[:, :100] = 1000.0  # a warm-up transient that must be ignored everywhere
    raw[0, 100:] = np.tile([1.0, -1.0], 450)
    raw[1, 100:] = np.tile([2.0, -2.0], 450)
    res = {"traditional": 0.5 * raw, "patchmlp": 0.25 * raw}
    rows = metrics.metric_rows("s1", "2024-01-01T00:00:00", 1.5, raw, res, valid_from=100, fwhm_bins=20)
    df = pd.DataFrame(rows)
    assert list(df.columns) == metrics.SEGMENT_COLUMNS
    assert len(df) == 4
    r = df.set_index(["controller", "axis"])
    assert r.loc[("traditional", "x"), "rms_raw"] == pytest.approx(1.0)
    assert r.loc[("traditional", "y"), "p2v_raw"] == pytest.approx(4.0)
    assert r.loc[("traditional", "x"), "g_rms"] == pytest.approx(0.5)
    assert r.loc[("patchmlp", "y"), "g_p2v"] == pytest.approx(0.25)
    assert r.loc[("patchmlp", "x"), "rms"] == pytest.approx(0.25)
    with pytest.raises(DataError):
        metrics.metric_rows("s1", "", 0, raw, {"bad": raw[:, :10]}, valid_from=0)
    with pytest.raises(DataError):
        metrics.metric_rows("s1", "", 0, raw, res, valid_from=n)


def _table(gains: dict, hours=None):
    """Hand-made segments table: gains[controller] = list over segments of (g_x, g_y) for every metric."""
    rows = []
    n = len(next(iter(gains.values())))
    hours = hours if hours is not None else list(range(n))
    for c, per_seg in gains.items():
        for s, (gx, gy) in enumerate(per_seg):
            for axis, g in (("x", gx), ("y", gy)):
                rows.append({"segment_id": f"s{s}", "start_time": "", "hours": hours[s], "controller": c,
                             "axis": axis, "rms": g * 10.0, "p2v": g * 40.0, "fwhm": g * 20.0,
                             "rms_raw": 10.0, "p2v_raw": 40.0, "fwhm_raw": 20.0,
                             "g_rms": g, "g_p2v": g, "g_fwhm": g})
    return pd.DataFrame(rows)


def test_reductions_on_a_hand_table():
    df = _table({
        "traditional": [(0.5, 0.5), (0.4, 0.8)],
        "patchmlp": [(0.4, 0.25), (0.4, 0.4)],
        "oracle": [(0.1, 0.1), (0.2, 0.2)],
    })
    red = metrics.reductions(df)
    assert set(red["predictor"]) == {"patchmlp", "oracle"}
    r = red.set_index(["predictor", "axis", "metric"])
    # x: per-segment reductions 20 % and 0 %
    assert r.loc[("patchmlp", "x", "rms"), "reduction_pct"] == pytest.approx(10.0)
    assert r.loc[("patchmlp", "x", "rms"), "median_pct"] == pytest.approx(10.0)
    assert r.loc[("patchmlp", "x", "rms"), "std_pct"] == pytest.approx(np.std([20, 0], ddof=1))
    assert r.loc[("patchmlp", "x", "rms"), "sem_pct"] == pytest.approx(np.std([20, 0], ddof=1) / np.sqrt(2))
    # of the means: (0.45 - 0.4) / 0.45
    assert r.loc[("patchmlp", "x", "p2v"), "reduction_of_mean_pct"] == pytest.approx(0.05 / 0.45 * 100)
    # y: 50 % and 50 %
    assert r.loc[("patchmlp", "y", "fwhm"), "reduction_pct"] == pytest.approx(50.0)
    assert r.loc[("patchmlp", "y", "fwhm"), "n_segments"] == 2
    with pytest.raises(DataError):
        metrics.reductions(df, baseline="nope")


def test_capture_fraction_on_a_hand_table():
    df = _table({
        "traditional": [(0.5, 0.5), (0.4, 0.8)],
        "patchmlp": [(0.4, 0.25), (0.4, 0.4)],
        "oracle": [(0.0, 0.0), (0.2, 0.0)],
    })
    cap = metrics.capture_fraction(df).set_index(["predictor", "axis"])
    assert set(cap.index.get_level_values(0)) == {"patchmlp"}
    # x: (0.5-0.4)/(0.5-0) = 0.2, (0.4-0.4)/(0.4-0.2) = 0 -> mean 0.1; of means (0.45-0.4)/(0.45-0.1)
    assert cap.loc[("patchmlp", "x"), "capture_mean"] == pytest.approx(0.1)
    assert cap.loc[("patchmlp", "x"), "capture_of_means"] == pytest.approx(0.05 / 0.35)
    assert cap.loc[("patchmlp", "y"), "capture_mean"] == pytest.approx(0.5)
    assert metrics.capture_fraction(df[df["controller"] != "oracle"]).empty


def test_gain_drift_recovers_a_linear_trend():
    hours = np.linspace(0, 10, 50)
    g = 0.5 + 0.02 * hours  # +0.2 per 10 h
    df = _table({"traditional": [(v, 0.5) for v in g]}, hours=list(hours))
    d = metrics.gain_drift(df).set_index(["controller", "axis", "metric"])
    assert d.loc[("traditional", "x", "rms"), "slope_per_10h"] == pytest.approx(0.2)
    assert d.loc[("traditional", "x", "rms"), "p_value"] < 1e-10
    assert d.loc[("traditional", "y", "fwhm"), "slope_per_10h"] == pytest.approx(0.0, abs=1e-12)
    assert d.loc[("traditional", "x", "p2v"), "n_segments"] == 50


def test_keyword_defaults_are_the_schemas():
    assert_signature_defaults(metrics.fwhm, {"bins": "metrics.fwhm_bins"})
    assert_signature_defaults(metrics.gains, {"fwhm_bins": "metrics.fwhm_bins"})
    assert_signature_defaults(metrics.metric_rows, {"fwhm_bins": "metrics.fwhm_bins"})

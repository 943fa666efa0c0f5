"""Each figure function renders from small fixed inputs to a valid PNG and PDF."""


import numpy as np
import pytest
import pandas as pd

import tiny_results as _tiny
check_images = _tiny.check_images

TS = 0.000244
N = 2000
T = np.arange(N) * TS
RAW = np.vstack([np.sin(2 * np.pi * 20 * T), np.cos(2 * np.pi * 40 * T)]) + 3.0
RES = {"traditional": 0.5 * (RAW - 3.0), "patchmlp": 0.3 * (RAW - 3.0)}


def test_mirror_step_and_bode(tmp_path):
    from predictive_pointing.control.mirror import mirror_tf, step_response
    from predictive_pointing.control.pid import PIDGains, pid_tf
    from predictive_pointing.figures import control_figs

    t, y = step_response(200.0, 0.35, TS)
    check_images(control_figs.plot_mirror_step(t, y, tmp_path / "step", 200.0, 0.35, synthetic=True))
    check_images(control_figs.plot_bode(mirror_tf(200.0, 0.35, TS), pid_tf(PIDGains(0.5, 0.05), TS),
                                        tmp_path / "bode", TS))


def test_trajectories_and_distribution(tmp_path):
    from predictive_pointing.figures import distribution, timeseries

    res = {k: v.copy() for k, v in RES.items()}
    res["patchmlp"][:, :50] = np.nan  # warm-up
    check_images(timeseries.plot_trajectories(TS, RAW, res, tmp_path / "traj", valid_from=50, max_points=500))
    check_images(distribution.plot_distribution(RAW, res, tmp_path / "dist", valid_from=50, max_points=300))


def test_spectral_figures(tmp_path):
    from predictive_pointing.figures import spectra_figs
    from predictive_pointing.spectra import cumulative_rms

    series = {"raw": RAW, **RES}
    f, psds = spectra_figs.compute_psds(series, TS, nperseg=512)
    assert psds["raw"].shape == (2, len(f))
    check_images(spectra_figs.plot_psd(f, psds, tmp_path / "lin"))
    check_images(spectra_figs.plot_psd(f, psds, tmp_path / "log", log=True))
    check_images(spectra_figs.plot_psd(f, {"raw": psds["raw"]}, tmp_path / "raw", log=True))
    check_images(spectra_figs.plot_allan(None, spectra_figs.compute_allan(series, TS), tmp_path / "allan"))
    crms = {k: cumulative_rms(f, p)[1] for k, p in psds.items() if k != "raw"}
    check_images(spectra_figs.plot_cumulative_rms(f, crms, tmp_path / "crms"))


def test_failure_spectra(tmp_path):
    from predictive_pointing.figures import failures

    f = np.linspace(0, 300, 301)
    base = np.vstack([np.exp(-f / 50), np.exp(-f / 60)]) + 1e-3
    bad = base.copy()
    bad[:, 68] += 1.0
    check_images(failures.plot_failure_spectra(f, base, {"s7": bad, "s9": bad * 1.1}, tmp_path / "fail"))


def test_gains_over_time(tmp_path):
    from predictive_pointing.figures import gains

    rows = [dict(segment_id=f"s{i}", hours=i * 0.1, controller=c, axis=a, g_rms=g, g_p2v=g, g_fwhm=g)
            for i in range(6) for a in "xy" for c, g in (("traditional", 0.5), ("patchmlp", 0.6 if i == 3 else 0.4))]
    fails = pd.DataFrame(dict(segment_id=["s3", "s4"], degraded=[True, False]))
    check_images(gains.plot_gains_over_time(pd.DataFrame(rows), tmp_path / "gains", fails, synthetic=True))


def test_prediction_error_and_comparison(tmp_path):
    from predictive_pointing.figures import comparison, prediction_error

    d = prediction_error.delayed(RAW, TS, 0.6e-3)
    assert np.isnan(d[0, 0]) and np.allclose(d[:, 10], np.interp(10 - 0.6e-3 / TS, np.arange(N), RAW[0]), atol=1) 
    check_images(prediction_error.plot_prediction_error(TS, RAW, RAW + 0.01, d, tmp_path / "err", valid_from=5))
    red = pd.DataFrame([dict(predictor=p, axis=a, metric=m, reduction_pct=5.0, sem_pct=1.0)
                        for p in ("persistence", "patchmlp", "oracle") for a in "xy" for m in ("rms", "p2v", "fwhm")])
    check_images(comparison.plot_predictor_comparison(red, tmp_path / "cmp"))


def test_adaptation_sliding_rms_and_worst_minute(tmp_path):
    import pandas as pd

    from predictive_pointing.figures.adaptation import plot_adaptation, sliding_rms, worst_minute

    r = np.vstack([np.r_[np.ones(50), -np.ones(50)], np.r_[np.zeros(90), 10 * np.ones(10)]])
    s = sliding_rms(r, 10)
    assert np.isnan(s[0, 8]) and s[0, 9] == pytest.approx(1.0) and s[1, 99] == pytest.approx(9.0)
    seg = pd.DataFrame([dict(segment_id=sid, controller=c, axis=a, g_rms=g)
                        for sid, gs in {"a": (0.5, 0.2), "b": (0.5, 0.9), "c": (0.5, 0.4)}.items()
                        for c, g in zip(("traditional", "feedforward"), gs) for a in "xy"])
    assert worst_minute(seg) == "b" and worst_minute(seg, "absent") is None
    ts, n = 1e-3, 2000
    raw = np.random.default_rng(0).normal(size=(2, n))
    paths = plot_adaptation(ts, raw, {"traditional": 0.5 * raw, "supervised": 0.4 * raw}, tmp_path / "a",
                            active=np.vstack([np.r_[np.zeros(n // 2), np.ones(n // 2)], np.ones(n)]), switches=[n // 2])
    assert {p.suffix for p in paths} == {".png", ".pdf"}

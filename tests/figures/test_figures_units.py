"""Each figure function, from small hand-made inputs: what it draws (line data, bars, labels,
scales, legends, marked lines, titles) and that it writes a valid PNG and PDF.

The figures are caught as they are saved (``saved_figures``, tests/helpers/figure_spy.py).
"""

import numpy as np
import pandas as pd
import pytest
from figure_spy import hlines_at, legend_labels, line, lines, texts, vlines_at, xy

import tiny_results as _tiny

check_images = _tiny.check_images

TS = 0.000244
N = 2000
T = np.arange(N) * TS
RAW = np.vstack([np.sin(2 * np.pi * 20 * T), np.cos(2 * np.pi * 40 * T)]) + 3.0
RES = {"traditional": 0.5 * (RAW - 3.0), "patchmlp": 0.3 * (RAW - 3.0)}
SYNTHETIC = "SYNTHETIC DATA (PHELIX twin)"


def _lab(name):
    from predictive_pointing.figures._common import label

    return label(name)


def _col(name):
    from matplotlib.colors import to_hex

    from predictive_pointing.figures._common import color

    return to_hex(color(name))


def _hex(artist):
    from matplotlib.colors import to_hex

    return to_hex(artist.get_color())


# ----------------------------------------------------------------------------- helpers
def test_envelope_known_answer():
    from predictive_pointing.figures._common import envelope

    t = np.arange(10.0)
    x = np.array([0, 5, 1, -3, 2, 2, 9, 0, 1, 1], dtype=float)
    tt, xx = envelope(t, x, max_points=4)  # two bins of five: (min, max) in time order
    assert list(tt) == [1, 3, 6, 7] and list(xx) == [5, -3, 9, 0]
    tt, xx = envelope(t, x, max_points=10)  # short enough: unchanged
    assert tt is t and xx is x
    x[:5] = np.nan
    tt, xx = envelope(t, x, max_points=4)
    assert np.isnan(xx[:2]).all() and list(tt[:2]) == [0, 0] and list(xx[2:]) == [9, 0]


# ----------------------------------------------------------------------------- control
def test_mirror_step_marks_overshoot_and_settling(tmp_path, saved_figures):
    from predictive_pointing.figures import control_figs

    t = np.arange(10) * 1e-3
    y = np.array([0, 0.5, 1.2, 0.9, 1.05, 1.01, 1.0, 1.0, 1.0, 1.0])
    check_images(control_figs.plot_mirror_step(t, y, tmp_path / "step", 200.0, 0.35, synthetic=True))
    fig = saved_figures["step"]
    (ax,) = fig.axes
    pos = line(ax, "mirror position")
    np.testing.assert_allclose(xy(pos)[0], t * 1e3)  # ms
    np.testing.assert_allclose(xy(pos)[1], y)
    assert pos.get_drawstyle() == "steps-post"
    assert hlines_at(ax) == [1.0]  # the unit command
    assert vlines_at(ax) == [pytest.approx(5.0)]  # last sample outside 2 %: 4 ms -> settled at 5 ms
    txt = texts(fig)
    assert "2 % settling 5.0 ms" in txt and "overshoot 20 %" in txt and SYNTHETIC in txt
    assert ax.get_title() == "Mirror step response (f = 200 Hz, ζ = 0.35)"
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("time (ms)", "position (normalised)")
    assert ax.get_xlim() == pytest.approx((0.0, 9.0))


def test_mirror_step_of_the_model_shows_its_overshoot(tmp_path, saved_figures):
    """The 200 Hz, zeta 0.35 mirror overshoots by exp(-pi zeta / sqrt(1 - zeta^2)) = 31 %."""
    import re

    from predictive_pointing.control.mirror import step_response
    from predictive_pointing.figures import control_figs

    t, y = step_response(200.0, 0.35, TS)
    control_figs.plot_mirror_step(t, y, tmp_path / "step", 200.0, 0.35)
    fig = saved_figures["step"]
    (shown,) = [float(m.group(1)) for s in texts(fig) if (m := re.fullmatch(r"overshoot (\d+) %", s))]
    assert shown == pytest.approx(100 * np.exp(-np.pi * 0.35 / np.sqrt(1 - 0.35 ** 2)), abs=1.5)
    assert SYNTHETIC not in texts(fig)  # synthetic=False: no mark


def test_bode_curves_margins_and_crossover(tmp_path, saved_figures):
    import warnings

    import control as ct

    from predictive_pointing.control.mirror import mirror_tf
    from predictive_pointing.control.pid import PIDGains, pid_tf
    from predictive_pointing.figures import control_figs

    mirror, pid = mirror_tf(200.0, 0.35, TS), pid_tf(PIDGains(0.5, 0.05), TS)
    check_images(control_figs.plot_bode(mirror, pid, tmp_path / "bode", TS))
    am, ap = saved_figures["bode"].axes
    names = ["mirror G", "PID C", "open loop C·G"]
    for ax in (am, ap):
        assert ax.get_xscale() == "log" and [ln.get_label() for ln in lines(ax)] == names
    f, g = xy(line(am, "mirror G"))
    assert f[0] == pytest.approx(1.0) and f[-1] == pytest.approx(0.999 * 0.5 / TS)  # to Nyquist
    assert abs(g[0]) < 0.05  # the mirror's DC gain is 1
    # resonance of the second-order mirror: at f_n sqrt(1 - 2 zeta^2), 1 / (2 zeta sqrt(1 - zeta^2)) high
    z = 0.35
    assert f[np.argmax(g)] == pytest.approx(200.0 * np.sqrt(1 - 2 * z ** 2), rel=0.02)
    assert g.max() == pytest.approx(-20 * np.log10(2 * z * np.sqrt(1 - z ** 2)), abs=0.3)
    # the open loop is C times G: dB and degrees add
    c, cg = xy(line(am, "PID C"))[1], xy(line(am, "open loop C·G"))[1]
    np.testing.assert_allclose(cg, g + c, atol=1e-6)
    pg, pc, pcg = (xy(line(ap, n))[1] for n in names)
    np.testing.assert_allclose(np.mod(pcg - pg - pc + 180, 360) - 180, 0, atol=1e-6)
    for name, mag in zip(names, (g, c, cg)):
        np.testing.assert_allclose(mag, control_figs.bode_data({"mirror G": mirror, "PID C": pid,
                                                                "open loop C·G": pid * mirror}[name], f)[0])
    # margins: the text states python-control's, the vertical line sits where |C G| crosses 0 dB
    with warnings.catch_warnings():  # python-control falls back to 'frd' for discrete loops
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, _sm, wpc, wgc, _ = ct.stability_margins(pid * mirror)
    fgc = wgc / (2 * np.pi)
    assert f"PM = {pm:.1f}° at {fgc:.1f} Hz" in "\n".join(t.get_text() for t in am.texts)
    assert vlines_at(am)[0] == pytest.approx(fgc) and vlines_at(ap)[0] == pytest.approx(fgc)
    assert abs(np.interp(np.log(fgc), np.log(f), cg)) < 0.1
    assert hlines_at(am) == [0.0] and hlines_at(ap) == [-180.0]
    assert (am.get_ylabel(), ap.get_ylabel(), ap.get_xlabel()) == ("magnitude (dB)", "phase (deg)", "frequency (Hz)")


# ----------------------------------------------------------------------------- time series
def test_trajectories_draw_the_input_series(tmp_path, saved_figures):
    from predictive_pointing.figures import timeseries

    res = {k: v.copy() for k, v in RES.items()}
    res["patchmlp"][:, :50] = np.nan  # warm-up
    res["oracle"] = 0.1 * RAW  # not asked for: not drawn
    check_images(timeseries.plot_trajectories(TS, RAW, res, tmp_path / "traj", valid_from=50, units="um",
                                              title="Trajectories of s7", synthetic=True))
    fig = saved_figures["traj"]
    t = np.arange(50, N) * TS
    names = ["raw", "traditional", "patchmlp"]
    for i, ax in enumerate(fig.axes):
        assert [ln.get_label() for ln in lines(ax)] == [_lab(n) for n in names]
        raw = line(ax, _lab("raw"))
        np.testing.assert_allclose(xy(raw)[0], t)
        np.testing.assert_allclose(xy(raw)[1], RAW[i, 50:] - RAW[i, 50:].mean())  # centred on its mean
        for n in ("traditional", "patchmlp"):
            np.testing.assert_allclose(xy(line(ax, _lab(n)))[1], res[n][i, 50:])
            assert _hex(line(ax, _lab(n))) == _col(n)
        assert ax.get_ylabel() == f"{'xy'[i]} − mean (um)"
        assert ax.get_xlim() == pytest.approx((t[0], t[-1]))
    assert fig.axes[-1].get_xlabel() == "time (s)"
    assert legend_labels(fig.axes[0].get_legend()) == [_lab(n) for n in names]
    assert fig.get_suptitle() == "Trajectories of s7" and SYNTHETIC in texts(fig)


def test_trajectories_of_a_long_trace_are_its_envelope(tmp_path, saved_figures):
    from predictive_pointing.figures import timeseries

    timeseries.plot_trajectories(TS, RAW, RES, tmp_path / "traj", max_points=500)
    for i, ax in enumerate(saved_figures["traj"].axes):
        tr = xy(line(ax, _lab("traditional")))[1]
        assert len(tr) == 500 and tr.max() == RES["traditional"][i].max() and tr.min() == RES["traditional"][i].min()


def test_distribution_scatter_and_marginals(tmp_path, saved_figures):
    from predictive_pointing.figures import distribution

    rng = np.random.default_rng(3)
    raw = np.vstack([rng.normal(0, 1.0, 1500), rng.normal(0, 3.0, 1500)]) + 7.0  # y three times wider
    res = {"traditional": 0.5 * (raw - 7.0), "patchmlp": 0.25 * (raw - 7.0), "oracle": raw}
    check_images(distribution.plot_distribution(raw, res, tmp_path / "dist", valid_from=20, max_points=5000))
    fig = saved_figures["dist"]
    ax, axx, axy = fig.axes
    names = ["raw", "traditional", "patchmlp"]
    series = {"raw": raw, **res}
    centred = {n: series[n][:, 20:] - series[n][:, 20:].mean(axis=1, keepdims=True) for n in names}
    assert len(ax.collections) == 3  # one scatter per series, oracle not asked for
    for sc, n in zip(ax.collections, names):
        pts = np.asarray(sc.get_offsets())
        assert pts.shape == (1480, 2)  # every sample (max_points above n)
        np.testing.assert_allclose(pts[np.lexsort(pts.T)], centred[n].T[np.lexsort(centred[n])])
    lim = 1.1 * max(np.percentile(np.abs(c), 99.9) for c in centred.values())
    assert ax.get_xlim() == pytest.approx((-lim, lim)) and ax.get_ylim() == pytest.approx((-lim, lim))
    # marginal densities: integrate to ~1, x on the top panel (horizontal), y on the side panel (vertical)
    sd = {}
    for panel, (n, (g, d)) in [(0, (n, xy(ln))) for n, ln in zip(names, lines(axx))] + \
                               [(1, (n, xy(ln)[::-1])) for n, ln in zip(names, axy.get_lines())]:
        assert np.trapezoid(d, g) == pytest.approx(1.0, abs=0.02)
        sd[panel, n] = np.sqrt(np.trapezoid(d * g ** 2, g))
    for n in names:
        assert sd[1, n] / sd[0, n] == pytest.approx(3.0, rel=0.1)  # the y axis is the wide one
    assert sd[0, "traditional"] / sd[0, "raw"] == pytest.approx(0.5, rel=0.02)
    assert sd[0, "patchmlp"] / sd[0, "raw"] == pytest.approx(0.25, rel=0.02)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x − mean (px)", "y − mean (px)")
    assert legend_labels(fig.legends[0]) == [_lab(n) for n in names]


# ----------------------------------------------------------------------------- spectra
def test_psd_known_peaks_and_plotted_data(tmp_path, saved_figures):
    from predictive_pointing.figures import spectra_figs

    series = {"raw": RAW, **RES}
    f, psds = spectra_figs.compute_psds(series, TS, nperseg=512)
    assert psds["raw"].shape == (2, len(f))
    df = f[1] - f[0]
    assert abs(f[np.argmax(psds["raw"][0])] - 20.0) <= df and abs(f[np.argmax(psds["raw"][1])] - 40.0) <= df
    check_images(spectra_figs.plot_psd(f, psds, tmp_path / "lin", fmax=200.0))
    check_images(spectra_figs.plot_psd(f, psds, tmp_path / "log", log=True))
    check_images(spectra_figs.plot_psd(f, {"raw": psds["raw"]}, tmp_path / "raw", log=True, title="Raw PSD"))
    for stem, fmax in (("lin", 200.0), ("log", 300.0)):
        fig = saved_figures[stem]
        keep = f <= fmax
        for i, ax in enumerate(fig.axes):
            assert [ln.get_label() for ln in lines(ax)] == [_lab(n) for n in series]
            for n in series:
                fx, p = xy(line(ax, _lab(n)))
                np.testing.assert_allclose(fx, f[keep])
                np.testing.assert_allclose(p, psds[n][i][keep])
            assert ax.get_title() == f"{'XY'[i]} axis" and ax.get_xlim() == (0.0, fmax)
            assert ax.get_yscale() == ("log" if stem == "log" else "linear")
        assert fig.axes[0].get_ylabel() == "PSD (px²/Hz)" and fig.axes[0].get_xlabel() == "frequency (Hz)"
        assert legend_labels(fig.axes[1].get_legend()) == [_lab(n) for n in series]
    assert saved_figures["lin"].axes[0].get_ylim()[0] == 0.0
    assert saved_figures["lin"].get_suptitle() == "Power spectral density (linear scale)"
    raw_fig = saved_figures["raw"]
    assert raw_fig.get_suptitle() == "Raw PSD" and raw_fig.axes[1].get_legend() is None  # one series: no legend
    assert [ln.get_label() for ln in lines(raw_fig.axes[0])] == [_lab("raw")]


def test_allan_and_cumulative_rms(tmp_path, saved_figures):
    from predictive_pointing.figures import spectra_figs
    from predictive_pointing.spectra import cumulative_rms

    series = {"raw": RAW, **RES}
    adevs = spectra_figs.compute_allan(series, TS)
    check_images(spectra_figs.plot_allan(None, adevs, tmp_path / "allan"))
    for i, ax in enumerate(saved_figures["allan"].axes):
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        for n, (taus, a) in adevs.items():
            tau, dev = xy(line(ax, _lab(n)))
            np.testing.assert_allclose(tau, taus)
            np.testing.assert_allclose(dev, a[i])
    assert saved_figures["allan"].axes[0].get_xlabel() == "averaging time τ (s)"
    assert saved_figures["allan"].axes[0].get_ylabel() == "Allan deviation (px)"

    f, psds = spectra_figs.compute_psds(series, TS, nperseg=512)
    crms = {k: cumulative_rms(f, p)[1] for k, p in psds.items() if k != "raw"}
    check_images(spectra_figs.plot_cumulative_rms(f, crms, tmp_path / "crms", units="um"))
    fig = saved_figures["crms"]
    top = max(float(np.max(c)) for c in crms.values())
    for i, ax in enumerate(fig.axes):
        for n, c in crms.items():
            np.testing.assert_allclose(xy(line(ax, _lab(n)))[1], c[i])
            # the end value is the residual's RMS (Parseval): 0.5 and 0.3 of a unit sine
            end = xy(line(ax, _lab(n)))[1][-1]
            assert end == pytest.approx({"traditional": 0.5, "patchmlp": 0.3}[n] / np.sqrt(2), rel=0.05)
            assert f"{end:.3g}" in [t.get_text() for t in ax.texts]
        assert ax.get_ylim() == pytest.approx((0.0, 1.12 * top))
    assert fig.axes[0].get_ylabel() == "cumulative RMS (um)"
    assert legend_labels(fig.axes[1].get_legend()) == [_lab(n) for n in crms]


def test_failure_spectra_welch_excess_band_and_marked_line(tmp_path, saved_figures):
    """White noise; the degraded minutes add a 67.7 Hz line: their excess over training peaks there."""
    from predictive_pointing.figures import failures
    from predictive_pointing.spectra import welch_psd

    ts, n = 0.244e-3, 40_000
    rng = np.random.default_rng(3)
    t = np.arange(n) * ts
    noise = lambda: rng.normal(size=(2, n))
    line_ = np.vstack([np.sin(2 * np.pi * 67.7 * t), 0.5 * np.sin(2 * np.pi * 67.7 * t)])
    train = noise()
    degraded = {"s7": noise() + line_, "s9": noise() + 1.5 * line_}
    good = {f"g{k}": noise() for k in range(3)}
    spec = failures.failure_spectra(train, degraded, good, ts, nperseg=2048, fmax=250.0)
    f_ref, p_ref = welch_psd(train, ts, nperseg=2048, fmax=250.0)
    np.testing.assert_allclose(spec["f"], f_ref)
    np.testing.assert_allclose(spec["train"], p_ref)
    check_images(failures.plot_failure_spectra(spec, tmp_path / "fail", lines_hz=(67.7,), excess_db=10.0, fmax=250.0,
                                               units="um"))
    fig = saved_figures["fail"]
    top, bottom = fig.axes[:2], fig.axes[2:4]
    keep = (f_ref > 0) & (f_ref <= 250.0)
    for i in range(2):
        assert [ln.get_label() for ln in lines(top[i])] == ["training minute", "degraded s7", "degraded s9"]
        np.testing.assert_allclose(xy(line(top[i], "training minute"))[1], p_ref[i][keep])
        assert _hex(line(top[i], "training minute")) == "#000000"
        band = [c for c in top[i].collections if c.get_label().startswith("good minutes")]
        assert len(band) == 1 and band[0].get_label() == "good minutes (3, min-max)"
        excess = [ln for ln in bottom[i].get_lines() if len(ln.get_xdata()) == keep.sum()]
        assert len(excess) == 2
        for ln in excess:
            fx, dbs = xy(ln)
            assert abs(fx[np.argmax(dbs)] - 67.7) < 1.0 and dbs.max() > 10.0
            assert np.median(np.abs(dbs)) < 2.0  # noise like training elsewhere
        assert 67.7 in vlines_at(top[i]) and 67.7 in vlines_at(bottom[i])
        assert hlines_at(bottom[i]) == [0.0, 10.0]
        assert top[i].get_yscale() == "log" and bottom[i].get_xlim() == (0.0, 250.0)
        assert top[i].get_title() == f"{'XY'[i]} axis"
    assert "67.7 Hz" in texts(fig) and fig.axes[0].get_ylabel() == "Welch PSD (um²/Hz)"
    assert legend_labels(fig.legends[0]) == ["good minutes (3, min-max)", "training minute", "degraded s7", "degraded s9"]
    assert fig.get_suptitle() == "Degraded minutes (2) vs the training minute"
    # more degraded minutes than drawn: the title says how many in all
    many = {**spec, "degraded": {f"a{k}": spec["degraded"]["s7"] for k in range(8)}, "n_degraded": 20}
    failures.plot_failure_spectra(many, tmp_path / "many", lines_hz=(50.0, 120.0), fmax=250.0)
    fig = saved_figures["many"]
    assert len(lines(fig.axes[0])) == 1 + failures.MAX_DEGRADED_SHOWN
    assert fig.get_suptitle() == f"Degraded minutes (20, {failures.MAX_DEGRADED_SHOWN} shown) vs the training minute"
    assert vlines_at(fig.axes[0]) == [50.0, 120.0]


def test_gains_over_time_panels_circles_and_bands(tmp_path, saved_figures):
    from matplotlib.patches import Rectangle

    from predictive_pointing.figures import gains

    # distinct values per metric (+0, +1, +2) and axis (+0, +0.1): a swapped panel shows
    rows = [dict(segment_id=f"s{i}", hours=i * 0.1, controller=c, axis=a,
                 **{f"g_{m}": g + r + 0.1 * ("xy".index(a)) for r, m in enumerate(("rms", "p2v", "fwhm"))})
            for i in (5, 0, 4, 1, 3, 2) for a in "xy"
            for c, g in (("traditional", 0.5), ("patchmlp", 0.6 if i == 3 else 0.4))]
    fails = pd.DataFrame(dict(segment_id=["s3", "s4"], degraded=[True, False]))
    check_images(gains.plot_gains_over_time(pd.DataFrame(rows), tmp_path / "gains", fails, synthetic=True))
    fig = saved_figures["gains"]
    assert len(fig.axes) == 6
    hours = np.arange(6) * 0.1
    for k, ax in enumerate(fig.axes):
        r, c = divmod(k, 2)
        off = r + 0.1 * c
        assert [ln.get_label() for ln in lines(ax)] == [_lab("traditional"), _lab("patchmlp")]
        h, g = xy(line(ax, _lab("traditional")))
        np.testing.assert_allclose(h, hours)  # sorted by time
        np.testing.assert_allclose(g, 0.5 + off)
        np.testing.assert_allclose(xy(line(ax, _lab("patchmlp")))[1], [0.4 + off] * 3 + [0.6 + off] + [0.4 + off] * 2)
        (circles,) = ax.collections  # the one segment where the predictive PID is worse
        np.testing.assert_allclose(circles.get_offsets(), [[0.3, 0.6 + off]])
        (band,) = [p for p in ax.patches if isinstance(p, Rectangle)]  # the degraded segment s3
        assert band.get_x() == pytest.approx(0.26) and band.get_width() == pytest.approx(0.08)
        assert ax.get_ylabel() == f"G$_{{{('RMS', 'P2V', 'FWHM')[r]}}}$ ({'xy'[c]})"
    assert [fig.axes[k].get_title() for k in (0, 1)] == ["X axis", "Y axis"]
    assert fig.axes[-1].get_xlabel() == "time since training segment (h)"
    assert legend_labels(fig.legends[0]) == [_lab("traditional"), _lab("patchmlp"), "predictive worse",
                                             "failure (all three worse)"]
    gains.plot_gains_over_time(pd.DataFrame(rows), tmp_path / "nofail", None)
    fig = saved_figures["nofail"]
    assert not fig.axes[0].patches and "failure (all three worse)" not in legend_labels(fig.legends[0])


def test_prediction_error_lines_and_rms(tmp_path, saved_figures):
    from predictive_pointing.figures import prediction_error

    d = prediction_error.delayed(RAW, TS, 0.6e-3)
    assert np.isnan(d[0, 0]) and np.allclose(d[:, 10], np.interp(10 - 0.6e-3 / TS, np.arange(N), RAW[0]), atol=1)
    np.testing.assert_allclose(d[1, 10], np.interp((10 - 0.6e-3 / TS) * TS, T, RAW[1]))
    check_images(prediction_error.plot_prediction_error(TS, RAW, RAW + 0.01, d, tmp_path / "err", valid_from=5,
                                                        units="um", name="linear"))
    fig = saved_figures["err"]
    trace_axes, hist_axes = fig.axes[0::2], fig.axes[1::2]
    n = N - 5
    w = int(round(0.1 / TS))
    sl = slice(n // 2 - w // 2, n // 2 - w // 2 + w)
    t = (np.arange(n) + 5) * TS
    for i, (ax, ha) in enumerate(zip(trace_axes, hist_axes)):
        err_d = (d - RAW)[i, 5:]
        rms_d = np.sqrt(np.nanmean(err_d ** 2))
        lab_d, lab_f = f"0.6 ms delay (RMS {rms_d:.3g})", "prediction (RMS 0.01)"
        assert [ln.get_label() for ln in lines(ax)] == [lab_d, lab_f]
        np.testing.assert_allclose(xy(line(ax, lab_d))[0], t[sl])
        np.testing.assert_allclose(xy(line(ax, lab_d))[1], err_d[sl])
        np.testing.assert_allclose(xy(line(ax, lab_f))[1], 0.01, atol=1e-12)
        assert _hex(line(ax, lab_f)) == _col("linear") and _hex(line(ax, lab_d)) == _col("traditional")
        assert ax.get_ylabel() == f"{'xy'[i]} error (um)" and ha.get_xlabel() == f"{'xy'[i]} error (um)"
        assert len(ha.patches) == 2  # two step histograms
    assert trace_axes[-1].get_xlabel() == "time (s)"
    assert trace_axes[0].get_title() == "Error against the true position (0.1 s excerpt)"


def test_predictor_comparison_bars(tmp_path, saved_figures):
    from matplotlib.collections import PathCollection
    from matplotlib.colors import to_hex
    from matplotlib.container import BarContainer

    from predictive_pointing.figures import comparison

    preds = ("oracle", "custom", "persistence", "patchmlp")  # shown in comparison.ORDER, unknown ones last
    red = pd.DataFrame([dict(predictor=p, axis=a, metric=m.upper() if p == "oracle" else m,
                             reduction_pct=10.0 * (j + 1) + ia + 0.1 * im, sem_pct=0.5 + 0.1 * j)
                        for j, p in enumerate(preds) for ia, a in enumerate("xy")
                        for im, m in enumerate(("rms", "p2v", "fwhm"))])
    check_images(comparison.plot_predictor_comparison(red, tmp_path / "cmp", synthetic=True))
    fig = saved_figures["cmp"]
    present = ["persistence", "patchmlp", "oracle", "custom"]
    width = 0.8 / len(present)
    for im, ax in enumerate(fig.axes):
        assert ax.get_title() == ("RMS", "P2V", "FWHM")[im]
        bars = [c for c in ax.containers if isinstance(c, BarContainer)]
        assert len(bars) == len(present)  # one group per controller
        for jj, (p, bc) in enumerate(zip(present, bars)):
            j = preds.index(p)
            assert len(bc.patches) == 2
            np.testing.assert_allclose([b.get_height() for b in bc.patches], [10.0 * (j + 1) + ia + 0.1 * im
                                                                               for ia in (0, 1)])
            np.testing.assert_allclose([b.get_x() + b.get_width() / 2 for b in bc.patches],
                                       [a - 0.4 + width * (jj + 0.5) for a in (0, 1)])
            assert to_hex(bc.patches[0].get_facecolor()) == _col(p)
            segs = bc.errorbar.lines[2][0].get_segments()
            np.testing.assert_allclose([s[1][1] - s[0][1] for s in segs], 2 * (0.5 + 0.1 * j))
        (paper,) = [c for c in ax.collections if isinstance(c, PathCollection)]  # the paper's diamonds
        jp = present.index("patchmlp")
        metric = ("rms", "p2v", "fwhm")[im]
        want = [[a - 0.4 + width * (jp + 0.5), comparison.PAPER[("xy"[a], metric)]] for a in (0, 1)]
        np.testing.assert_allclose(paper.get_offsets(), want)
        assert hlines_at(ax) == [0.0]
    assert fig.axes[0].get_ylabel() == "reduction vs traditional PID (%)"
    labels = legend_labels(fig.legends[0])
    assert sorted(labels) == sorted([_lab(p) for p in present] + ["paper (Patch-MLP)"])
    assert SYNTHETIC in texts(fig)
    comparison.plot_predictor_comparison(red, tmp_path / "nopaper", paper=None)
    assert not [c for c in saved_figures["nopaper"].axes[0].collections if isinstance(c, PathCollection)]
    assert "paper (Patch-MLP)" not in legend_labels(saved_figures["nopaper"].legends[0])


def test_adaptation_sliding_rms_and_worst_minute(tmp_path, saved_figures):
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
    raw = np.random.default_rng(0).normal(size=(2, n)) * np.array([[1.0], [2.0]])
    residuals = {"traditional": 0.5 * raw, "supervised": 0.4 * raw, "patchmlp": raw}  # patchmlp: not shown
    active = np.vstack([np.r_[np.zeros(n // 2), np.ones(n // 2)], np.ones(n)])
    paths = plot_adaptation(ts, raw, residuals, tmp_path / "a", active=active, switches=[n // 2], units="um",
                            title="Segment s4")
    assert {p.suffix for p in paths} == {".png", ".pdf"}
    check_images(paths)
    fig = saved_figures["a"]
    top, bottom, sup = fig.axes
    for i, ax in enumerate((top, bottom)):
        assert [ln.get_label() for ln in lines(ax)] == [_lab("traditional"), _lab("supervised")]
        tt, trad = xy(line(ax, _lab("traditional")))
        np.testing.assert_allclose(tt, np.arange(n) * ts)
        np.testing.assert_allclose(trad, sliding_rms(residuals["traditional"], 250)[i], equal_nan=True)
        sv = xy(line(ax, _lab("supervised")))[1]
        ok = np.isfinite(sv)
        np.testing.assert_allclose(trad[ok] / sv[ok], 1.25)
        assert np.nanmedian(trad) == pytest.approx(0.5 * (1.0, 2.0)[i], rel=0.1)  # 0.5 of a unit (x), 2 (y) noise
        assert line(ax, _lab("supervised")).get_linestyle() == "--"
        assert ax.get_yscale() == "log" and ax.get_ylabel() == f"{'xy'[i]} RMS, 250 ms (um)"
    act = [ln for ln in sup.get_lines() if ln.get_label() in ("x axis", "y axis")]
    assert [ln.get_label() for ln in act] == ["x axis", "y axis"]
    for ln, row in zip(act, active):
        np.testing.assert_allclose(xy(ln)[1], row)
        assert ln.get_drawstyle() == "steps-post"
    assert vlines_at(sup) == [pytest.approx(1.0)]  # the switch at sample 1000
    assert [t.get_text() for t in sup.get_yticklabels()] == ["PID", "learned"]
    assert sup.get_xlabel() == "time in the minute (s)" and fig.get_suptitle() == "Segment s4"
    plot_adaptation(ts, raw, residuals, tmp_path / "b")
    assert len(saved_figures["b"].axes) == 2  # no supervisor panel without its state


def test_loss_curve_draws_the_history(tmp_path, saved_figures):
    from predictive_pointing.figures.training import plot_loss_curve

    h = {"train_loss": [1.0, 0.5, 0.3, 0.35], "val_loss": [1.2, 0.6, 0.4, 0.45], "best_epoch": 3, "trainer": "fast"}
    check_images(plot_loss_curve(h, tmp_path / "loss", synthetic=True))
    fig = saved_figures["loss"]
    (ax,) = fig.axes
    for name, key in (("training", "train_loss"), ("validation", "val_loss")):
        ep, loss = xy(line(ax, name))
        assert list(ep) == [1, 2, 3, 4] and list(loss) == h[key]
    assert [list(v) for v in xy(line(ax, "best epoch 3"))] == [[3], [0.4]]  # the star at the best validation
    assert vlines_at(ax) == [3.0]
    assert ax.get_yscale() == "log" and (ax.get_xlabel(), ax.get_ylabel()) == ("epoch", "MSE (min-max scaled)")
    assert ax.get_title() == "Patch-MLP training (fast trainer)" and SYNTHETIC in texts(fig)
    assert legend_labels(ax.get_legend()) == ["training", "validation", "best epoch 3"]
    plot_loss_curve({**h, "best_epoch": 0, "epoch": [10, 20, 30, 40]}, tmp_path / "nobest", synthetic=False)
    (ax,) = saved_figures["nobest"].axes
    assert list(xy(line(ax, "training"))[0]) == [10, 20, 30, 40] and not vlines_at(ax)
    assert legend_labels(ax.get_legend()) == ["training", "validation"]


def test_keyword_defaults_are_the_schemas():
    from schema_defaults import assert_signature_defaults  # tests/helpers

    from predictive_pointing.figures import failures, prediction_error, spectra_figs

    fmax = {"fmax": "diagnostics.fmax_hz"}
    assert_signature_defaults(spectra_figs.compute_psds, {**fmax, "nperseg": "diagnostics.nperseg"})
    assert_signature_defaults(spectra_figs.plot_psd, fmax, not_config={"log", "units", "title", "synthetic"})
    assert_signature_defaults(spectra_figs.plot_cumulative_rms, fmax, not_config={"units", "synthetic"})
    assert_signature_defaults(failures.plot_failure_spectra, {**fmax, "excess_db": "diagnostics.excess_db"},
                              not_config={"lines_hz", "units", "synthetic"})
    assert_signature_defaults(failures.failure_spectra, {**fmax, "nperseg": "diagnostics.nperseg"})
    assert_signature_defaults(prediction_error.plot_prediction_error,
                              {"delay_ms": "control.delay_ms", "name": "metrics.paper_controller"},
                              not_config={"valid_from", "window_s", "units", "synthetic"})

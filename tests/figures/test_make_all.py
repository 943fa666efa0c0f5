"""make_all.make_figures on a tiny results folder (tests/helpers/tiny_results.py): every figure
is written, and each shows the results folder's own data (showcase segment, controllers,
tables, PID gains, forecasts)."""

import json

import numpy as np
import pytest
from figure_spy import legend_labels, line, lines, texts, vlines_at, xy
from tiny_results import CFG, CONTROLLERS, build_tiny_results, check_images

from predictive_pointing.figures._common import label

SYNTHETIC = "SYNTHETIC DATA (PHELIX twin)"


def _npz(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_make_figures_writes_every_figure(tmp_path, saved_figures):
    from matplotlib.container import BarContainer

    from predictive_pointing.control.mirror import mirror_tf
    from predictive_pointing.control.pid import PIDGains, pid_tf
    from predictive_pointing.data.segments import read_index
    from predictive_pointing.figures.control_figs import bode_data
    from predictive_pointing.figures.make_all import FIGURES, make_figures
    from predictive_pointing.results import showcase_id

    results, index = build_tiny_results(tmp_path / "res")
    # gains of its own, so the Bode plot must read control/pid.json (not the config's defaults)
    (results / "control" / "pid.json").write_text(json.dumps({"kp": 0.8, "ki": 0.02, "kd": 0.0, "tuned": True}))
    assert showcase_id(read_index(index), 135) == "s2"
    paths = make_figures(results, index, tmp_path / "figs", CFG)
    names = {p.name for p in paths}
    assert names == {f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")}
    check_images(paths)
    figs = saved_figures
    assert set(figs) == set(FIGURES)
    for name, fig in figs.items():
        assert SYNTHETIC in texts(fig), name  # the twin's figures are marked

    # trajectories: the showcase segment s2 (2.25 h after s0), raw centred, both controllers' residuals
    sim = _npz(results / "simulate" / "s2.npz")
    v0 = int(sim["valid_from"])
    fig = figs["trajectories"]
    assert fig.get_suptitle() == "Beam-centre trajectories (segment s2, 2.25 h after training)"
    shown = ["raw", "traditional", "patchmlp"]
    for i, ax in enumerate(fig.axes):
        assert [ln.get_label() for ln in lines(ax)] == [label(n) for n in shown]
        raw = sim["raw"][i, v0:].astype(float)
        np.testing.assert_allclose(xy(line(ax, label("raw")))[1], raw - raw.mean(), atol=1e-5)
        np.testing.assert_allclose(xy(line(ax, label("raw")))[0], np.arange(v0, raw.size + v0) * sim["ts"])
        for c in ("traditional", "patchmlp"):
            np.testing.assert_allclose(xy(line(ax, label(c)))[1], sim[f"residual_{c}"][i, v0:])
        assert ax.get_ylabel() == f"{'xy'[i]} − mean (px)"  # the index's units
    assert legend_labels(figs["distribution"].legends[0]) == [label(n) for n in shown]
    for name in ("psd_linear", "psd_log", "allan", "cumulative_rms"):
        want = shown if name != "cumulative_rms" else shown[1:]
        assert [ln.get_label() for ln in lines(figs[name].axes[0])] == [label(n) for n in want], name
    assert figs["psd_log"].axes[0].get_yscale() == "log" and figs["psd_linear"].axes[0].get_yscale() == "linear"
    assert [ln.get_label() for ln in lines(figs["psd_raw"].axes[0])] == [label("raw")]
    assert figs["psd_raw"].get_suptitle() == "Power spectral density of the uncontrolled beam jitter"
    assert figs["psd_log"].axes[0].get_xlim() == (0.0, CFG["diagnostics"]["fmax_hz"])

    # gains over time: the three test segments at 1, 2, 3 h; patchmlp worse than the PID in s2 only
    ax = figs["gains_over_time"].axes[0]
    h, g = xy(line(ax, label("traditional")))
    assert list(h) == [1.0, 2.0, 3.0] and g == pytest.approx([0.6] * 3)
    assert xy(line(ax, label("patchmlp")))[1] == pytest.approx([0.4, 0.7, 0.4])
    np.testing.assert_allclose(ax.collections[0].get_offsets(), [[2.0, 0.7]])

    # failure spectra: the degraded segment s2 against the training segment, its novel line marked
    ax = figs["failure_spectra"].axes[0]
    assert [ln.get_label() for ln in lines(ax)] == ["training minute", "degraded s2"]
    assert vlines_at(ax) == [pytest.approx(67.7)]
    assert [c.get_label() for c in ax.collections] == ["good minutes (2, min-max)"]  # s1, s3

    # Bode: the gains of control/pid.json, the configured mirror
    ts = float(sim["ts"])
    am = figs["bode"].axes[0]
    f, mag = xy(line(am, "PID C"))
    np.testing.assert_allclose(mag, bode_data(pid_tf(PIDGains(0.8, 0.02, 0.0), ts), f)[0])
    np.testing.assert_allclose(xy(line(am, "mirror G"))[1], bode_data(mirror_tf(200.0, 0.35, ts), f)[0])
    assert figs["mirror_step"].axes[0].get_title() == "Mirror step response (f = 200 Hz, ζ = 0.35)"

    # prediction error: the Patch-MLP's forecast of s2 against the truth
    fc = _npz(results / "forecasts" / "s2.npz")["patchmlp"].astype(float)
    err = (fc - sim["raw"].astype(float))[:, v0:]
    ax = figs["prediction_error"].axes[0]
    (pred,) = [ln for ln in lines(ax) if ln.get_label().startswith("prediction")]
    assert pred.get_label() == f"prediction (RMS {np.sqrt(np.nanmean(err[0] ** 2)):.3g})"
    n = err.shape[1]
    w = int(round(0.1 / ts))
    np.testing.assert_allclose(xy(pred)[1], err[0, n // 2 - w // 2: n // 2 - w // 2 + w], atol=1e-6)

    # adaptation: the minute where the static feedforward fares worst (all alike here: the first, s1)
    fig = figs["adaptation"]
    assert fig.get_suptitle() == "Segment s1: where the static filter fares worst vs the PID"
    assert [ln.get_label() for ln in lines(fig.axes[0])] == [label("traditional"), label("feedforward")]

    # predictor comparison: one bar group per predictor of tables/reductions.csv (10 + k per cent)
    preds = ["persistence", "linear", "patchmlp", "oracle", "feedforward"]
    for ax in figs["predictor_comparison"].axes:
        bars = [c for c in ax.containers if isinstance(c, BarContainer)]
        assert [[b.get_height() for b in bc.patches] for bc in bars] == [[10.0 + k] * 2 for k in range(5)]
    assert sorted(legend_labels(figs["predictor_comparison"].legends[0])) == sorted(
        [label(p) for p in preds] + ["paper (Patch-MLP)"])


def test_figures_work_without_the_patchmlp(tmp_path, caplog, saved_figures):
    """predictors: [persistence] (no Patch-MLP): the paper's figures compare the first predictive PID."""
    import logging

    from predictive_pointing.figures._common import color
    from predictive_pointing.figures.make_all import FIGURES, make_figures

    results, index = build_tiny_results(tmp_path / "res", controllers=["traditional", "persistence", "oracle"])
    assert "patchmlp" in CONTROLLERS
    cfg = {**CFG, "predictors": ["persistence"], "metrics": {"paper_controller": "patchmlp"}}
    with caplog.at_level(logging.WARNING):
        paths = make_figures(results, index, tmp_path / "figs", cfg)
    assert "comparing 'persistence' instead" in caplog.text
    assert {p.name for p in paths} == {f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")}
    want = [label("raw"), label("traditional"), label("persistence")]
    assert [ln.get_label() for ln in lines(saved_figures["trajectories"].axes[0])] == want
    assert legend_labels(saved_figures["distribution"].legends[0]) == want
    assert [ln.get_label() for ln in lines(saved_figures["gains_over_time"].axes[0])] == want[1:]
    ax = saved_figures["prediction_error"].axes[0]
    (pred,) = [ln for ln in lines(ax) if ln.get_label().startswith("prediction")]
    from matplotlib.colors import to_hex

    assert to_hex(pred.get_color()) == to_hex(color("persistence"))  # the persistence forecast

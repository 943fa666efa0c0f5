"""The realism figure: one panel per sensing x mirror error, each controller's mean reduction
over the noise levels, the reference condition dashed, flagged loops crossed at 0, files written."""

import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from figure_spy import hlines_at, legend_labels, line, lines, texts, xy  # noqa: E402
from test_realism import _rows  # noqa: E402

from predictive_pointing import realism  # noqa: E402
from predictive_pointing.figures._common import label  # noqa: E402
from predictive_pointing.figures.realism import plot_realism  # noqa: E402


def test_plot_realism_draws_the_table(tmp_path, saved_figures):
    # _rows (tests/test_realism.py): reference upstream, no noise, exact mirror; grid: downstream,
    # noise 'floor', mirror +10 %. linear: 20 % (reference), 10 % (grid); feedforward: 50 %, diverges.
    table = realism.summarise(_rows())
    paths = plot_realism(table, tmp_path / "realism", synthetic=True)
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size > 0 for p in paths)
    fig = saved_figures["realism"]
    (ax,) = fig.axes  # one grid panel: downstream, +10 %
    assert ax.get_title() == "downstream, mirror +10 %"
    assert [ln.get_label() for ln in lines(ax)] == [label("linear"), label("feedforward")]  # not the PID itself
    x, y = xy(line(ax, label("linear")))
    assert list(x) == [0] and y == pytest.approx([10.0])  # mean of x and y
    _, y_ff = xy(line(ax, label("feedforward")))
    assert np.isnan(y_ff).all()  # no number made up for a diverging loop ...
    (cross,) = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert [list(v) for v in xy(cross)] == [[0.0], [0.0]]  # ... but a cross at 0
    dashed = sorted(float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_linestyle() == "--")
    assert dashed == pytest.approx([20.0, 50.0])  # the reference condition of linear and feedforward
    assert 0.0 in hlines_at(ax)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["floor"]
    assert ax.get_ylabel() == "RMS reduction vs PID (%)"
    assert legend_labels(fig.legends[0]) == [label("linear"), label("feedforward")]
    assert any("SYNTHETIC" in t for t in texts(fig))


def test_plot_realism_one_panel_per_condition(tmp_path, saved_figures):
    rows = _rows()
    # a second grid condition: mirror -10 %, noise '2x'; linear 10 % lower RMS there
    extra = [{**r, "mirror_error_pct": -10.0, "noise": "2x",
              "rms": r["rms"] * (0.9 if r["controller"] == "linear" else 1.0)}
             for r in rows if not r["reference"]]
    plot_realism(realism.summarise(rows + extra), tmp_path / "realism")
    fig = saved_figures["realism"]
    assert [ax.get_title() for ax in fig.axes] == ["downstream, mirror +10 %", "downstream, mirror -10 %"]
    for ax in fig.axes:
        assert [t.get_text() for t in ax.get_xticklabels()] == ["floor", "2x"]
    _, y = xy(line(fig.axes[1], label("linear")))
    assert np.isnan(y[0]) and y[1] == pytest.approx(100 * (1 - 0.9 * 1.08 / 1.2))
    assert not any("SYNTHETIC" in t for t in texts(fig))

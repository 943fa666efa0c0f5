"""The bound figure: every controller's RMS gain per minute over the day, the bound drawn under them."""

import matplotlib
import numpy as np
import pandas as pd
import pytest

matplotlib.use("Agg")

from figure_spy import legend_labels, line, lines, texts, xy  # noqa: E402

from predictive_pointing.figures._common import label  # noqa: E402
from predictive_pointing.figures.bound import plot_bound  # noqa: E402


def _tables():
    rows, brows = [], []
    for sid, h in (("s2", 2.0), ("s1", 1.0), ("s3", 3.0)):  # out of time order on purpose
        for c, g in (("traditional", 0.5), ("feedforward", 0.2), ("lqg", 0.15), ("oracle", 0.01)):
            for axis, k in (("x", 1.0), ("y", 2.0)):
                rows.append(dict(segment_id=sid, hours=h, controller=c, axis=axis, g_rms=g * k * h))
        for axis, k in (("x", 1.0), ("y", 2.0)):
            brows.append(dict(segment_id=sid, axis=axis, bound_gain=0.05 * k * h))
    return pd.DataFrame(rows), pd.DataFrame(brows)


def test_plot_bound_draws_every_controller_over_the_bound(tmp_path, saved_figures):
    seg, bound = _tables()
    paths = plot_bound(seg, bound, tmp_path / "bound", synthetic=True)
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size > 0 for p in paths)
    fig = saved_figures["bound"]
    assert "SYNTHETIC DATA (PHELIX twin)" in texts(fig)
    ax_x, ax_y = fig.axes
    want = ["minimum-variance bound", label("traditional"), label("feedforward"), label("lqg")]  # no oracle
    assert [ln.get_label() for ln in lines(ax_x)] == want
    for ax, k in ((ax_x, 1.0), (ax_y, 2.0)):
        x, y = xy(line(ax, "minimum-variance bound"))
        assert list(x) == [1.0, 2.0, 3.0] and y == pytest.approx(0.05 * k * np.array([1.0, 2.0, 3.0]))
        _, g = xy(line(ax, label("lqg")))
        assert g == pytest.approx(0.15 * k * np.array([1.0, 2.0, 3.0]))
        assert ax.get_yscale() == "log"
    assert legend_labels(fig.legends[0])[0] == "minimum-variance bound"


def test_plot_bound_without_a_bound_table(tmp_path, saved_figures):
    seg, _ = _tables()
    plot_bound(seg, None, tmp_path / "bound")
    fig = saved_figures["bound"]
    assert "no bound table" in fig.get_suptitle()
    assert "minimum-variance bound" not in [ln.get_label() for ln in lines(fig.axes[0])]

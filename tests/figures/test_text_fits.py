"""Every figure's titles and legends lie inside the canvas at the size it is saved.

A title that runs off the figure (or a legend placed below it) is cut in the PNG and the PDF:
``style.save`` writes the canvas as it is, with no tight bounding box. The figures are those
the workflow writes: make_all's, the realism figure, the loss curve and the data summary.
"Inside" is the figure's own size (figsize): the layout is made for it, and a title wider than
it makes savefig's tight bounding box pad the picture with empty space.
"""

import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_realism import _rows  # noqa: E402
from tiny_results import CFG, build_tiny_results  # noqa: E402

TOL_PX = 1.0  # rounding of the renderer
SYNTHETIC_MARK = "SYNTHETIC DATA (PHELIX twin)"
#: figures known not to fit yet, with where the fix belongs (the test fails once one fits: remove it here)
PENDING: dict[str, str] = {}


def outside(fig) -> list[str]:
    """Descriptions of the title, axes-title, figure-text and legend boxes not inside the canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # style.save closed the figure: draw it on a fresh canvas of its size
    canvas.draw()
    renderer = canvas.get_renderer()
    w, h = fig.bbox.width, fig.bbox.height
    # the synthetic-data mark sits under everything by design (style.mark_synthetic; savefig's tight
    # bounding box keeps it); every other figure text counts
    items = [("suptitle", fig._suptitle)] + [(f"text {t.get_text()[:30]!r}", t) for t in fig.texts
                                             if t.get_text() != SYNTHETIC_MARK and t is not fig._suptitle]
    items += [(f"figure legend {k}", lg) for k, lg in enumerate(fig.legends)]
    for k, ax in enumerate(fig.axes):
        if not ax.get_visible():
            continue
        for t in (ax.title, ax._left_title, ax._right_title):
            items.append((f"axes {k} title {t.get_text()[:30]!r}", t))
        if ax.get_legend() is not None:
            items.append((f"axes {k} legend", ax.get_legend()))
    bad = []
    for name, artist in items:
        if artist is None or not artist.get_visible() or (hasattr(artist, "get_text") and not artist.get_text()):
            continue
        bb = artist.get_window_extent(renderer)
        if bb.x0 < -TOL_PX or bb.y0 < -TOL_PX or bb.x1 > w + TOL_PX or bb.y1 > h + TOL_PX:
            bad.append(f"{name}: {bb.x0:.0f}..{bb.x1:.0f} x {bb.y0:.0f}..{bb.y1:.0f} px on a {w:.0f} x {h:.0f} canvas")
    return bad


def test_outside_sees_a_title_off_the_canvas():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 2))
    fig.suptitle("a title far too long for a two-inch figure to hold on one line")
    ax.plot([0, 1], label="x")
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0))
    bad = outside(fig)
    plt.close(fig)
    assert any(b.startswith("suptitle") for b in bad) and any(b.startswith("figure legend") for b in bad)


def test_every_workflow_figure_fits(tmp_path, saved_figures):
    from predictive_pointing import realism
    from predictive_pointing.data.statistics import write_summary
    from predictive_pointing.figures.make_all import make_figures
    from predictive_pointing.figures.realism import plot_realism
    from predictive_pointing.figures.training import plot_loss_curve

    results, index = build_tiny_results(tmp_path / "res")
    make_figures(results, index, tmp_path / "figs", CFG)
    plot_realism(realism.summarise(_rows()), tmp_path / "realism", synthetic=True)
    plot_loss_curve({"trainer": "fast", "epoch": [1, 2, 3], "train_loss": [3e-4, 2e-4, 1.5e-4],
                     "val_loss": [3.2e-4, 2.1e-4, 1.8e-4], "best_epoch": 3}, tmp_path / "loss_curve", synthetic=True)
    write_summary(index, tmp_path / "summary.csv", tmp_path / "summary_psd")
    assert len(saved_figures) >= 17
    bad = {name: outside(fig) for name, fig in saved_figures.items()}
    bad = {k: v for k, v in bad.items() if v}
    assert set(bad) == set(PENDING), "\n".join(f"{k}: {v}" for k, v in bad.items())  # PENDING: fix, then remove

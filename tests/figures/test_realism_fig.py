"""The realism figure: one panel per sensing x mirror error, flagged loops drawn, files written."""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_realism import _rows  # noqa: E402

from predictive_pointing import realism  # noqa: E402
from predictive_pointing.figures.realism import plot_realism  # noqa: E402


def test_plot_realism_writes_png_and_pdf(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    table = realism.summarise(_rows())
    seen = {}
    real_save = plt.Figure.savefig

    def spy(fig, *a, **k):
        seen["texts"] = [t.get_text() for t in fig.texts]
        seen["axes"] = len(fig.axes)
        return real_save(fig, *a, **k)

    monkeypatch.setattr(plt.Figure, "savefig", spy)
    paths = plot_realism(table, tmp_path / "realism", synthetic=True)
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size > 0 for p in paths)
    assert seen["axes"] == 1  # one grid panel: downstream, +10 %
    assert any("SYNTHETIC" in t for t in seen["texts"])

"""Look inside the figures the figure modules build, not only at the files they write.

Every figure function ends with ``style.save(fig, stem)``. :func:`capture` wraps that call
(the files are still written) and keeps each :class:`matplotlib.figure.Figure` under the
name of its stem, so a test can assert on the artists: line data, bar heights, labels,
scales, legend entries, titles. ``plt.close`` (inside ``save``) leaves the artists intact.
The ``saved_figures`` fixture of tests/conftest.py is :func:`capture` for one test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def capture(monkeypatch) -> dict:
    """Wrap ``figures.style.save``; return the dict it fills: stem name -> Figure."""
    from predictive_pointing.figures import style

    seen: dict = {}
    real = style.save

    def spy(fig, stem, *args, **kwargs):
        p = Path(stem)
        name = p.stem if p.suffix in (".png", ".pdf") else p.name
        assert name not in seen, f"figure {name!r} built twice"
        seen[name] = fig
        return real(fig, stem, *args, **kwargs)

    monkeypatch.setattr(style, "save", spy)
    return seen


def lines(ax, with_labels: bool = True) -> list:
    """The Line2D artists of ``ax`` that carry a legend label (or all of them)."""
    out = list(ax.get_lines())
    return [ln for ln in out if not ln.get_label().startswith("_")] if with_labels else out


def line(ax, label: str):
    """The one line of ``ax`` labelled ``label``."""
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, f"{len(found)} lines labelled {label!r}: {[ln.get_label() for ln in ax.get_lines()]}"
    return found[0]


def xy(artist) -> tuple[np.ndarray, np.ndarray]:
    """The data of a Line2D as float arrays."""
    return np.asarray(artist.get_xdata(), dtype=float), np.asarray(artist.get_ydata(), dtype=float)


def legend_labels(legend) -> list[str]:
    """Texts of a legend (an Axes or Figure legend)."""
    assert legend is not None, "no legend"
    return [t.get_text() for t in legend.get_texts()]


def vlines_at(ax) -> list[float]:
    """x positions of the vertical lines (``axvline``) of ``ax``."""
    out = []
    for ln in ax.get_lines():
        x = np.asarray(ln.get_xdata(), dtype=float)
        y = np.asarray(ln.get_ydata(), dtype=float)
        if len(x) == 2 and x[0] == x[1] and list(y) == [0.0, 1.0] and ln.get_transform() is not ax.transData:
            out.append(float(x[0]))
    return out


def hlines_at(ax) -> list[float]:
    """y positions of the horizontal lines (``axhline``) of ``ax``."""
    out = []
    for ln in ax.get_lines():
        x = np.asarray(ln.get_xdata(), dtype=float)
        y = np.asarray(ln.get_ydata(), dtype=float)
        if len(y) == 2 and y[0] == y[1] and list(x) == [0.0, 1.0] and ln.get_transform() is not ax.transData:
            out.append(float(y[0]))
    return out


def texts(fig) -> list[str]:
    """Every text of the figure: figure texts, suptitle, axes titles, labels and annotations."""
    out = [t.get_text() for t in fig.texts] + [fig.get_suptitle()]
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
        out += [t.get_text() for t in ax.texts]
    return [t for t in out if t]

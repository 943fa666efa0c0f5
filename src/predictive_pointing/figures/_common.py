"""Small helpers shared by the figure modules (not a public API)."""

from __future__ import annotations

import numpy as np

from . import style

AXES = ("x", "y")


def color(name: str) -> str:
    """Colour of a controller/series name; grey for unknown names."""
    return style.COLORS.get(name, "#444444")


def label(name: str) -> str:
    """Legend label of a controller/series name."""
    return style.LABELS.get(name, name)


def as_2d(a, name: str = "series") -> np.ndarray:
    """``a`` as a float array of shape (2, n) (row 0 = x, row 1 = y); anything else is refused."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != 2:
        raise ValueError(f"{name}: expected shape (2, n), got {arr.shape}")
    return arr


def envelope(t: np.ndarray, x: np.ndarray, max_points: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Min/max envelope of a long trace for plotting.

    Keeps the visible amplitude band of a trace of 10^5 samples while drawing (and
    storing in the PDF) only ``2 * max_points / 2`` vertices.
    """
    n = len(x)
    nb = max_points // 2
    if n <= max_points or nb < 1:
        return t, x
    edges = np.linspace(0, n, nb + 1).astype(int)
    tt = np.empty(2 * nb)
    xx = np.empty(2 * nb)
    for i in range(nb):
        seg = x[edges[i]:edges[i + 1]]
        tseg = t[edges[i]:edges[i + 1]]
        if not np.isfinite(seg).any():
            tt[2 * i:2 * i + 2] = tseg[0]
            xx[2 * i:2 * i + 2] = np.nan
            continue
        a, b = np.nanargmin(seg), np.nanargmax(seg)
        lo, hi = sorted((a, b))
        tt[2 * i], tt[2 * i + 1] = tseg[lo], tseg[hi]
        xx[2 * i], xx[2 * i + 1] = seg[lo], seg[hi]
    return tt, xx


def unit_label(units: str | None) -> str:
    """``' (px)'`` style suffix for axis labels."""
    return f" ({units})" if units else ""

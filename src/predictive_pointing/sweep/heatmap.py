"""Heat maps of the sweep: reduction vs the traditional PID over (delay, mirror natural frequency).

One figure per controller: columns are the axes (x, y), rows the combinations of any
other swept key (damping, model latency, horizon); the colour is the reduction of the
chosen metric (positive = the controller beats the traditional PID), centred on 0, and
the black line is the break-even contour (reduction = 0) where prediction stops paying
off. A point missing from the grid (a table that is not a full product) stays blank.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .points import DELAY_KEY, FREQ_KEY


def grid(frame, x_key: str = DELAY_KEY, y_key: str = FREQ_KEY):
    """``(xs, ys, z)`` of one panel: sorted unique values and ``z[len(ys), len(xs)]`` (NaN where no point)."""
    x = frame[x_key].to_numpy(dtype=float)
    y = frame[y_key].to_numpy(dtype=float)
    xs, ys = np.unique(x), np.unique(y)
    z = np.full((len(ys), len(xs)), np.nan)
    z[np.searchsorted(ys, y), np.searchsorted(xs, x)] = frame["reduction_pct"].to_numpy(dtype=float)
    return xs, ys, z


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres (midpoints; half a step beyond the ends)."""
    if len(v) == 1:
        step = abs(v[0]) * 0.1 or 1.0
        return np.array([v[0] - step, v[0] + step])
    mid = (v[:-1] + v[1:]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def facet_keys(frame, keys: list[str]) -> list[str]:
    """The swept keys that need their own panel row: ``keys`` less those fixed by the others.

    A key whose value follows from the remaining keys and the two axes (e.g. a horizon
    chosen as the smallest the delay and latency allow) adds no panel of its own.
    """
    keys = list(keys)
    for key in sorted(keys, key=lambda k: k != "model.horizon"):
        rest = [k for k in keys if k != key]
        if not frame.duplicated([DELAY_KEY, FREQ_KEY, "axis", *rest]).any():
            keys = rest
    return keys


def has_break_even(z: np.ndarray) -> bool:
    """True when the panel holds both signs (a reduction = 0 contour exists inside it)."""
    finite = z[np.isfinite(z)]
    return bool(finite.size) and finite.min() < 0 < finite.max()


def plot_controller(summary, controller: str, metric: str, base: dict, out_stem: str | Path,
                    synthetic: bool = True) -> list[Path]:
    """Write the heat map of ``controller`` (PNG + PDF at ``out_stem``); return the paths.

    ``base`` gives the heat-map axes' values for a table that does not sweep them
    (``{dotted key: value}``, the run's config).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    from ..errors import DataError
    from ..figures import style
    from ..figures._common import label

    style.apply_style()
    sub = summary[(summary["controller"] == controller) & (summary["metric"] == metric)].copy()
    if sub.empty:
        raise DataError(f"sweep summary: no rows for controller {controller!r} and metric {metric!r}")
    for key in (DELAY_KEY, FREQ_KEY):
        if key not in sub.columns:
            sub[key] = base[key]
    params = [c for c in summary.columns if "." in c and c not in (DELAY_KEY, FREQ_KEY)]
    others = facet_keys(sub, [c for c in params if sub[c].nunique() > 1])
    combos = sorted(sub[others].drop_duplicates().itertuples(index=False, name=None)) if others else [()]
    axes_names = sorted(sub["axis"].unique())
    zmax = float(np.nanmax(np.abs(sub["reduction_pct"]))) if sub["reduction_pct"].notna().any() else 1.0
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-(zmax or 1.0), vmax=zmax or 1.0)

    fig, axs = plt.subplots(len(combos), len(axes_names), figsize=(style.PAGE_W, 2.6 * len(combos) + 0.6),
                            squeeze=False, constrained_layout=True)
    mesh, contour = None, False
    for i, combo in enumerate(combos):
        panel = sub
        for key, value in zip(others, combo):
            panel = panel[panel[key] == value]
        for j, axis in enumerate(axes_names):
            ax = axs[i][j]
            xs, ys, z = grid(panel[panel["axis"] == axis])
            mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(z), cmap="RdBu", norm=norm,
                                 shading="flat")
            for yi, yv in enumerate(ys):
                for xi, xv in enumerate(xs):
                    if np.isfinite(z[yi, xi]):
                        ax.text(xv, yv, f"{z[yi, xi]:.0f}", ha="center", va="center", fontsize=6)
            if has_break_even(z) and len(xs) > 1 and len(ys) > 1:
                ax.contour(xs, ys, np.ma.masked_invalid(z), levels=[0.0], colors="k", linewidths=1.5)
                contour = True
            ax.set_xticks(xs)
            ax.set_yticks(ys)
            ax.grid(False)
            ax.set_xlabel("system delay (ms)")
            ax.set_ylabel("mirror natural frequency (Hz)")
            extra = ", ".join(f"{k.split('.')[-1]}={v:g}" for k, v in zip(others, combo))
            ax.set_title(f"{axis} axis" + (f", {extra}" if extra else ""))
    cbar = fig.colorbar(mesh, ax=axs, shrink=0.9)
    cbar.set_label(f"{metric.upper()} reduction vs traditional PID (%)")
    red = sub["reduction_pct"].to_numpy(dtype=float)
    if contour:
        note = "black line: break-even, reduction = 0"
    elif np.nanmin(red) > 0:
        note = "better than the traditional PID at every point"
    else:
        note = "no break-even inside the grid" if np.nanmax(red) > 0 else "worse than the traditional PID at every point"
    fig.suptitle(f"{label(controller)} vs traditional PID ({note})")
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, out_stem)

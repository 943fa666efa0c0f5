"""One consistent figure style, the synthetic-data mark, and atomic PNG + PDF saving."""

from __future__ import annotations

import os
from pathlib import Path

from ..io import atomic_path

# matplotlib is imported by the functions that draw, not here: the recording stage reads the
# colours and labels below and needs no matplotlib. Files only, never a window.
os.environ.setdefault("MPLBACKEND", "Agg")

#: colours of the paper: raw blue, traditional PID orange, predictive PID green
COLORS = {
    "raw": "#1f77b4",
    "traditional": "#ff7f0e",
    "patchmlp": "#2ca02c",
    "linear": "#9467bd",
    "persistence": "#8c564b",
    "oracle": "#7f7f7f",
    "feedforward": "#d62728",
    "feedforward_adaptive": "#e377c2",
    "linear_adaptive": "#17becf",
    "supervised": "#000000",
    "patchmlp_retrained": "#bcbd22",
    "feedforward_neural": "#8b0000",
    "feedforward_robust": "#ff9896",
    "feedforward_neural_robust": "#c49c94",
    "patchmlp_control": "#98df8a",
    "lqg": "#7b4173",
    "lqg_adaptive": "#ce6dbd",
    "feedforward_identified": "#aec7e8",
}

LABELS = {
    "raw": "uncontrolled",
    "traditional": "traditional PID (0.6 ms delay)",
    "patchmlp": "Patch-MLP-driven PID",
    "linear": "linear-predictor PID",
    "persistence": "persistence PID",
    "oracle": "oracle PID (true future)",
    "feedforward": "control-aware feedforward",
    "feedforward_adaptive": "adaptive feedforward",
    "linear_adaptive": "adaptive linear-predictor PID",
    "supervised": "supervisor (PID / learned)",
    "patchmlp_retrained": "Patch-MLP PID, retrained on new lines",
    "feedforward_neural": "neural feedforward (Patch-MLP)",
    "feedforward_robust": "robust linear feedforward",
    "feedforward_neural_robust": "robust neural feedforward",
    "patchmlp_control": "control-aware Patch-MLP PID",
    "lqg": "LQG (identified vibration modes)",
    "lqg_adaptive": "LQG, re-identified online",
    "feedforward_identified": "adaptive feedforward, identified mirror",
}

#: width of one journal column and of a full page, inches
COLUMN_W = 3.5
PAGE_W = 7.2

RC = {
    "figure.dpi": 150,
    "savefig.dpi": 200,
    "font.size": 8,
    "axes.titlesize": 9,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.0,
    "savefig.bbox": "tight",
}


def apply_style() -> None:
    """Set the project's matplotlib style and the file-only Agg backend (idempotent; call it first)."""
    import matplotlib

    matplotlib.use("Agg")  # a no-op once it is the backend
    import matplotlib.pyplot as plt

    plt.rcParams.update(RC)


def mark_synthetic(fig, synthetic: bool = True) -> None:
    """Stamp a visible 'synthetic data' mark below everything already drawn, at the right.

    Call it last: it measures the figure's tight bounding box (titles, legends, labels) and
    places the mark just under it, so it never covers an axis label, a legend or data.
    """
    if not synthetic:
        return
    from matplotlib.transforms import Bbox

    renderer = fig.canvas.get_renderer()
    bbox = fig.get_tightbbox(renderer)  # inches
    w, h = fig.get_figwidth(), fig.get_figheight()
    mark = fig.text(
        bbox.x1 / w, bbox.y0 / h - 0.01, "SYNTHETIC DATA (PHELIX twin)", ha="right", va="top",
        fontsize=7, color="#b00020", alpha=0.8, fontweight="bold",
    )
    # the tight box with the mark, for save(): what savefig's "tight" would measure, without its two extra draws
    fig._pp_tight_inches = Bbox.union([bbox, mark.get_window_extent(renderer).transformed(fig.dpi_scale_trans.inverted())])


def save(fig, stem: str | os.PathLike, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    """Save ``fig`` as ``stem.png`` and ``stem.pdf`` atomically; close it; return the paths."""
    import matplotlib.pyplot as plt

    import matplotlib as mpl

    stem = Path(stem)
    if stem.suffix in (".png", ".pdf"):
        stem = stem.with_suffix("")
    kwargs = {}
    if mpl.rcParams["savefig.bbox"] == "tight" and fig.get_layout_engine() is None:
        # measured once here (or by mark_synthetic), not twice per format by savefig: the same box, padded as
        # savefig pads it; saves about half of the figures stage's drawing
        bbox = getattr(fig, "_pp_tight_inches", None) or fig.get_tightbbox(fig.canvas.get_renderer())
        kwargs["bbox_inches"] = bbox.padded(mpl.rcParams["savefig.pad_inches"])
    out = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, **kwargs)
        out.append(path)
    plt.close(fig)
    return out

"""Training-loss figure of the Patch-MLP: train and validation MSE per epoch."""

from __future__ import annotations

import os
from pathlib import Path

from . import style


def plot_loss_curve(history: dict, path_stem: str | os.PathLike, synthetic: bool) -> list[Path]:
    """Train and validation MSE (scaled units) per epoch on a log axis, best epoch marked."""
    import matplotlib.pyplot as plt

    style.apply_style()
    epochs = history.get("epoch") or list(range(1, len(history["train_loss"]) + 1))
    fig, ax = plt.subplots(figsize=(style.COLUMN_W, 2.4))
    ax.plot(epochs, history["train_loss"], "o-", ms=2.5, label="training", color=style.COLORS["raw"])
    ax.plot(epochs, history["val_loss"], "s-", ms=2.5, label="validation", color=style.COLORS["patchmlp"])
    best = history.get("best_epoch")
    if best and best > 0:
        ax.axvline(best, color="#555555", ls="--", lw=0.8)
        ax.plot([best], [history["val_loss"][best - 1]], "*", ms=8, color=style.COLORS["feedforward"],
                label=f"best epoch {best}")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (min-max scaled)")
    ax.set_title(f"Patch-MLP training ({history.get('trainer', '?')} trainer)")
    ax.legend()
    style.mark_synthetic(fig, synthetic)
    return style.save(fig, path_stem)

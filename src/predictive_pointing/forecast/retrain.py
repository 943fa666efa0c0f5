"""The paper's remedy, evaluated causally: retrain the Patch-MLP on the previous minute when it
shows a spectral line that the model's training minute lacked (``patchmlp_retrained``).

The plan (:func:`retrain_plan`) walks the test segments in time order. Before segment ``i``
starts, minute ``i - 1`` has been measured completely; the failure diagnostics
(:func:`predictive_pointing.diagnostics.novel_peaks`, config section ``diagnostics``) compare
it with the minute the model in force was trained on. If it has a novel line, the model is
fine-tuned on minute ``i - 1`` (:func:`fine_tune`) and used from segment ``i`` on; its training
minute becomes the reference for later comparisons. So a line that appears within a minute
is only caught one minute later, and a minute that first shows a line is always forecast by
the old model: the plan records both.

Plan columns: ``segment_id``, ``start_time``, ``model_from`` (the segment whose minute trained
the model used here; ``""`` = the original model), ``trigger`` (this segment's previous minute
triggered a retrain that takes effect here), ``novel_peaks_hz`` (of the previous minute vs the
reference, ``;``-separated).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ConfigError, DataError

NAME = "patchmlp_retrained"
PLAN_COLUMNS = ["segment_id", "start_time", "model_from", "trigger", "novel_peaks_hz"]
#: file names under ``models/retrained/``
PLAN_FILE = "plan.csv"


def model_file(models_dir: str | os.PathLike, trained_on: str) -> Path:
    """The fine-tuned checkpoint made from segment ``trained_on``'s minute."""
    return Path(models_dir) / "retrained" / f"{trained_on}.pt"


def retrain_plan(index_df: pd.DataFrame, diag: dict) -> pd.DataFrame:
    """Which model forecasts each test segment (see the module docstring)."""
    from ..data.segments import read_segment, train_segment
    from ..diagnostics import novel_peaks

    test = index_df[index_df["role"] == "test"].copy()
    test["_t"] = pd.to_datetime(test["start_time"], utc=True, errors="coerce")
    test = test.sort_values("_t", kind="stable")
    reference = train_segment(index_df).xy
    ref_ts = float(train_segment(index_df).ts)
    model_from, rows, previous = "", [], None
    for _, r in test.iterrows():
        trigger, peaks = False, []
        if previous is not None:
            found = novel_peaks(previous.xy, reference, previous.ts, int(diag["nperseg"]), float(diag["fmax_hz"]),
                                float(diag["excess_db"]), float(diag["prominence_db"]), train_ts=ref_ts)
            peaks = sorted(p for p, _ in found)
            if found:
                trigger, model_from = True, previous.segment_id
                reference, ref_ts = previous.xy, float(previous.ts)
        rows.append({"segment_id": str(r["segment_id"]), "start_time": str(r["start_time"]), "model_from": model_from,
                     "trigger": trigger, "novel_peaks_hz": ";".join(f"{p:.2f}" for p in peaks)})
        previous = read_segment(r["path"], r)
    return pd.DataFrame(rows, columns=PLAN_COLUMNS)


def read_plan(path: str | os.PathLike) -> pd.DataFrame:
    """A plan written by the ``retrain`` stage."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: retrain plan not found (run the retrain stage first)")
    plan = pd.read_csv(path, dtype={"segment_id": str, "model_from": str}, keep_default_na=False)
    missing = [c for c in PLAN_COLUMNS if c not in plan.columns]
    if missing:
        raise DataError(f"{path}: lacks column(s) {', '.join(missing)}")
    return plan


def triggers(plan: pd.DataFrame) -> list[str]:
    """Segments whose minute a model is fine-tuned on, in plan order."""
    return list(dict.fromkeys(s for s in plan["model_from"] if s))


def model_for(plan: pd.DataFrame, segment_id: str, models_dir: str | os.PathLike) -> Path:
    """The checkpoint that forecasts ``segment_id`` (the original ``patchmlp.pt`` before any retrain)."""
    rows = plan[plan["segment_id"] == str(segment_id)]
    if rows.empty:
        raise DataError(f"retrain plan: no test segment {segment_id!r}")
    src = rows.iloc[0]["model_from"]
    return model_file(models_dir, src) if src else Path(models_dir) / "patchmlp.pt"


def fine_tune(checkpoint: str | os.PathLike, xy: np.ndarray, ts: float, epochs: int, lr: float, threads: int):
    """Fine-tune the checkpoint's model on one minute ``xy (2, n)``; keeps its scaler and architecture.

    Returns the :class:`~predictive_pointing.model.train.TrainResult` (best validation weights,
    on that minute's own 80/20 split).
    """
    from dataclasses import replace

    from ..model.checkpoint import load_checkpoint
    from ..model.train import train_patchmlp

    if epochs < 1:
        raise ConfigError(f"retrain.epochs: expected >= 1, got {epochs}")
    model, scaler, meta = load_checkpoint(checkpoint)
    cfg = replace(model.cfg, epochs=int(epochs), lr=float(lr))
    return train_patchmlp(xy, ts, cfg, threads=threads, progress=False, init=(model, scaler))

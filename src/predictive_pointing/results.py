"""Reading a results folder (``results/<name>/``): simulations, tables, and which segments to show.

Shared by the figures and the record stages (formats: ``docs/ARCHITECTURE.md``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import DataError


def load_simulation(path: str | os.PathLike) -> dict:
    """One ``simulate/<id>.npz`` as a dict: raw, ts, valid_from, controllers and per
    controller ``residual``/``mirror``/``ref`` dicts (float64), and ``extra`` (``<controller>_<key>``
    -> array: what time-varying controllers report per sample)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: simulation result not found (run the simulate stage first)")
    with np.load(path, allow_pickle=False) as z:
        keys = set(z.files)
        if "raw" not in keys:
            raise DataError(f"{path}: lacks array 'raw'")
        names = [str(c) for c in z["controllers"]] if "controllers" in keys else sorted(
            k[len("residual_"):] for k in keys if k.startswith("residual_"))
        out = {
            "raw": z["raw"].astype(np.float64),
            "ts": float(z["ts"]) if "ts" in keys else float("nan"),
            "valid_from": int(z["valid_from"]) if "valid_from" in keys else 0,
            "controllers": names,
        }
        for part in ("residual", "mirror", "ref"):
            out[part] = {c: z[f"{part}_{c}"].astype(np.float64) for c in names if f"{part}_{c}" in keys}
        out["extra"] = {k[len("extra_"):]: z[k].astype(np.float64) for k in keys if k.startswith("extra_")}
        # the simulate stage stores residuals only; the mirror position is raw - residual
        for c, r in out["residual"].items():
            out["mirror"].setdefault(c, out["raw"] - r)
    return out


def showcase_id(index: pd.DataFrame, after_min: float) -> str:
    """The test segment whose start is closest to ``after_min`` minutes after training."""
    start = pd.to_datetime(index["start_time"], utc=True, errors="coerce")
    t0 = start[index["role"] == "train"].iloc[0]
    test = index["role"] == "test"
    if not test.any():
        raise DataError("index: no test segment to show")
    gap = ((start[test] - t0).dt.total_seconds() / 60.0 - after_min).abs()
    if gap.isna().all():
        return str(index.loc[test, "segment_id"].iloc[0])
    return str(index.loc[gap.idxmin(), "segment_id"])


def degraded_ids(failures: pd.DataFrame | None) -> list[str]:
    """Segment ids that ``failures.csv`` marks degraded (all three metrics)."""
    if failures is None or failures.empty or "degraded" not in failures:
        return []
    mask = failures["degraded"].astype(str).str.strip().str.lower().isin(["true", "1", "1.0"])
    return [str(s) for s in failures.loc[mask, "segment_id"]]


def novel_peaks(failures: pd.DataFrame | None, ids: list[str]) -> list[float]:
    """The novel-peak frequencies listed for ``ids`` (rounded to 0.1 Hz, most common first)."""
    if failures is None or "novel_peaks_hz" not in failures:
        return []
    vals = []
    for s in failures.loc[failures["segment_id"].astype(str).isin(ids), "novel_peaks_hz"].dropna():
        for tok in str(s).replace(";", " ").replace(",", " ").split():
            try:
                vals.append(round(float(tok), 1))
            except ValueError:
                continue
    return list(pd.Series(vals, dtype=float).value_counts().index[:3]) if vals else []


def read_table(path: Path, what: str) -> pd.DataFrame:
    """A CSV table of the results folder (``segment_id`` as text); a clear error if the stage has not run."""
    if not path.is_file():
        raise DataError(f"{path}: {what} not found (run the evaluate stage first)")
    return pd.read_csv(path, dtype={"segment_id": str})


def read_events(results_dir: str | os.PathLike, segment_id: str) -> pd.DataFrame:
    """The segment's events table (switches, updates; ``simulate/events/<id>.csv``), empty if none."""
    path = Path(results_dir) / "simulate" / "events" / f"{segment_id}.csv"
    if not path.is_file():
        return pd.DataFrame(columns=["segment_id", "controller", "sample", "time_s", "event"])
    return pd.read_csv(path, dtype={"segment_id": str, "controller": str})

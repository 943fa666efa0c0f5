"""``sweep/summary.csv``: one row per point, controller, axis and metric.

Read from each point's folder: ``point.json`` (its name and parameters, written by the
point's job) and ``tables/reductions.csv`` (the evaluate stage's table): the
reduction of the residual vs the traditional PID (mean over segments of the per-segment
reduction, paper eq.), its s.e.m., and the mean gain (residual / uncontrolled) of the
controller and of the traditional PID at that point.
"""

from __future__ import annotations

from pathlib import Path

#: columns after the point name and its parameters
VALUE_COLUMNS = ["controller", "axis", "metric", "reduction_pct", "sem_pct", "gain", "gain_traditional", "n_segments"]


def read_point(point_dir: str | Path) -> tuple[str, dict]:
    """``(name, {dotted key: value})`` of a point folder's ``point.json``."""
    import json

    from ..errors import DataError

    path = Path(point_dir) / "point.json"
    if not path.is_file():
        raise DataError(f"{path}: sweep point file not found (run its sweep_point job)")
    info = json.loads(path.read_text())
    if not isinstance(info.get("params"), dict) or not isinstance(info.get("point"), str):
        raise DataError(f"{path}: expected keys 'point' (name) and 'params' (dotted key -> value)")
    return info["point"], info["params"]


def summary_table(point_dirs):
    """The summary of the point folders ``point_dirs`` (each with ``point.json`` and ``tables/reductions.csv``)."""
    import pandas as pd

    from ..errors import DataError

    frames, params = [], None
    for point_dir in point_dirs:
        name, values = read_point(point_dir)
        if params is None:
            params = list(values)
        elif set(values) != set(params):
            raise DataError(f"{point_dir}: point sets {sorted(values)}, the others {sorted(params)}")
        path = Path(point_dir) / "tables" / "reductions.csv"
        if not path.is_file():
            raise DataError(f"{path}: reductions of sweep point {name} not found (run its sweep_point job)")
        red = pd.read_csv(path)
        need = ["predictor", "axis", "metric", "reduction_pct", "sem_pct", "gain_predictor_mean",
                "gain_baseline_mean", "n_segments"]
        missing = [c for c in need if c not in red.columns]
        if missing:
            raise DataError(f"{path}: lacks column(s) {', '.join(missing)}")
        if red.empty:
            raise DataError(f"{path}: no reduction rows")
        frame = pd.DataFrame({
            "controller": red["predictor"], "axis": red["axis"], "metric": red["metric"],
            "reduction_pct": red["reduction_pct"], "sem_pct": red["sem_pct"],
            "gain": red["gain_predictor_mean"], "gain_traditional": red["gain_baseline_mean"],
            "n_segments": red["n_segments"],
        })
        for key in reversed(params):
            frame.insert(0, key, values[key])
        frame.insert(0, "point", name)
        frames.append(frame)
    if not frames:
        raise DataError("sweep summary: no point folders given")
    return pd.concat(frames, ignore_index=True)[["point", *params, *VALUE_COLUMNS]]

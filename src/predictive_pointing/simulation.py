"""Simulating every configured controller on one segment, from the tuned artefacts.

Controllers (:mod:`predictive_pointing.control.registry`): the traditional PID, one
predictive PID per forecast array of ``forecasts/<id>.npz`` (``persistence``, ``linear``,
``patchmlp``, ``oracle``, ...), and the config's ``controllers`` (``feedforward``, the
adaptive and supervised ones, ...). Where a forecast does not exist yet (the forecasts'
``warmup`` leading samples) the predictive controllers follow the traditional reference,
so every loop starts the same way. Metrics count from ``valid_from`` (the same samples for
every controller; see :func:`~predictive_pointing.control.controllers.simulate_controllers`).

Outputs of one segment (:func:`segment_arrays`, :func:`segment_events`): ``raw`` and one
``residual_<c>`` per controller (float32; the mirror position is ``raw - residual``),
``extra_<c>_<key>`` for what a controller reports per sample (e.g. the supervisor's
``active`` share), and a table of events (switches, updates) with a ``controller`` column.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from .errors import DataError

log = logging.getLogger(__name__)

#: predictor arrays in this order first; any other array name follows, sorted
PREDICTOR_ORDER = ("persistence", "linear", "patchmlp", "oracle")
#: columns of the per-segment events table (controllers may add more)
EVENT_COLUMNS = ["controller", "sample", "time_s", "event"]


def read_forecasts(path: str | Path, n: int) -> tuple[dict, int]:
    """Predictor arrays ``(2, n)`` (float64, in :data:`PREDICTOR_ORDER`) and ``warmup`` of a forecasts file."""
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: cannot read forecasts ({exc})") from None
    with z:
        if "warmup" not in z.files:
            raise DataError(f"{path}: forecasts file lacks 'warmup'")
        warmup = int(z["warmup"])
        # predictor arrays are 2-D; scalars / 1-D entries are metadata and skipped
        others = sorted(f for f in z.files if f not in PREDICTOR_ORDER and f != "warmup" and z[f].ndim == 2)
        names = [p for p in PREDICTOR_ORDER if p in z.files] + others
        out = {}
        for name in names:
            arr = np.asarray(z[name], dtype=np.float64)
            if arr.shape != (2, n):
                raise DataError(f"{path}: forecast {name!r} has shape {arr.shape}, expected (2, {n})")
            if not np.all(np.isfinite(arr[:, warmup:])):
                raise DataError(f"{path}: forecast {name!r} has non-finite values after warmup={warmup}")
            out[name] = arr
    if not out:
        raise DataError(f"{path}: no forecast arrays")
    return out, warmup


def hours_between(start: str, ref: str) -> float:
    """Hours from ``ref`` to ``start`` (ISO times); NaN where either is unknown."""
    import pandas as pd

    a, b = pd.to_datetime(start, errors="coerce", utc=True), pd.to_datetime(ref, errors="coerce", utc=True)
    if pd.isna(a) or pd.isna(b):
        return float("nan")
    return float((a - b).total_seconds() / 3600.0)


def needs_live_forecasts(loop) -> bool:
    """True where the forecasters must run on what the controllers see (``d_hat``, or ``d`` plus
    sensor noise), not on the recorded signal: downstream sensing, sensor noise, a wrong mirror model."""
    from .control.downstream import mirrors_equal

    return loop.sensing == "downstream" or loop.noise is not None or not mirrors_equal(loop.mirror, loop.mirror_model)


def simulate_segment(cfg: dict, seg, forecasts: dict, warmup: int, control_dir: str | Path,
                     models_dir: str | Path | None = None):
    """Every controller of ``cfg`` on the segment ``seg``; returns the ``SegmentSimulation``.

    The loop is the tuned one with the config's sensing, sensor noise and mirror-model error
    (:func:`~predictive_pointing.control.downstream.configure_loop`). In the paper's setting
    (upstream, no noise, exact mirror) the predictive PIDs follow the precomputed ``forecasts``;
    otherwise the forecasters are loaded from ``models_dir`` and rerun on what the controllers see.
    """
    from .control.controllers import simulate_controllers
    from .control.downstream import configure_loop
    from .control.registry import Artefacts, build_controllers, load_loop, read_pid_info
    from .errors import ConfigError

    loop = load_loop(control_dir, seg.ts, cfg)
    loop = configure_loop(loop, cfg, read_pid_info(Path(control_dir) / "pid.json"), seg.segment_id, seg.xy.shape[1])
    if needs_live_forecasts(loop):
        from .forecast.registry import load_forecaster

        if models_dir is None:
            raise ConfigError("control.sensing downstream / control.noise / control.mirror_error: the simulate stage "
                              "needs --models-dir (the forecasters rerun on the sensed signal)")
        forecasts = {name: load_forecaster(name, cfg, models_dir, device=cfg["model"]["device"],
                                           segment_id=seg.segment_id) for name in forecasts}
    art = Artefacts(control_dir=Path(control_dir), models_dir=Path(models_dir) if models_dir else None,
                    forecasts=forecasts, warmup=warmup, segment_id=seg.segment_id)
    controllers = build_controllers(cfg, art, loop)
    return simulate_controllers(seg.xy, loop, controllers)


def segment_arrays(xy: np.ndarray, sim, ts: float) -> dict:
    """The arrays of ``simulate/<id>.npz`` (residuals and extras as float32)."""
    arrays = {"raw": np.asarray(xy, dtype=np.float32)}
    for c, res in sim.results.items():
        arrays[f"residual_{c}"] = res.residual(xy).astype(np.float32)
        for key, value in res.extra.items():
            arrays[f"extra_{c}_{key}"] = np.asarray(value, dtype=np.float32)
    arrays.update(controllers=np.array(sim.controllers), valid_from=np.int64(sim.valid_from), ts=np.float64(ts))
    return arrays


def segment_events(sim, segment_id: str):
    """All controllers' events of one segment as one table (columns start with :data:`EVENT_COLUMNS`)."""
    import pandas as pd

    frames = []
    for c, res in sim.results.items():
        if res.events is not None and len(res.events):
            frames.append(res.events.assign(controller=c))
    if not frames:
        return pd.DataFrame(columns=["segment_id"] + EVENT_COLUMNS)
    table = pd.concat(frames, ignore_index=True)
    table.insert(0, "segment_id", str(segment_id))
    first = ["segment_id"] + [c for c in EVENT_COLUMNS if c in table.columns]
    return table[first + [c for c in table.columns if c not in first]]


def segment_metric_rows(seg, sim, train_start: str, fwhm_bins: int) -> list[dict]:
    """The segment's rows of ``tables/segments.csv`` (every controller and axis)."""
    from .metrics import metric_rows

    return metric_rows(seg.segment_id, seg.start_time, hours_between(seg.start_time, train_start), seg.xy,
                       sim.residuals(seg.xy), sim.valid_from, fwhm_bins)

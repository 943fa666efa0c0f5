"""Stage ``simulate``: every controller on one segment, from the tuned PID and the forecasts.

Controllers (all with the same mirror and, except ``feedforward``, the same PID gains):

* ``traditional``: PID on ``ref = d(k Ts - delay)`` (exact fractional delay);
* one per predictor array of the forecasts file (``persistence``, ``linear``, ``patchmlp``,
  ``oracle``): PID on ``ref = timing.predictive_reference(forecast)``;
* ``feedforward``: the control-aware FIR command drives the mirror directly (no PID).

Warm-up: where a forecast does not exist yet (the forecasts' ``warmup`` leading samples)
the predictive controllers follow the traditional reference, so every loop starts the
same way (steady state on ``d[0]``, see ``control.closed_loop``). Metrics count from
``valid_from = warmup + settle`` (``settle``: samples for the slowest closed-loop mode to
decay to 1e-3 after that switch), the same samples for every controller.

Timing, mirror and gains come from ``--control-dir``'s ``pid.json`` (written by ``tune``),
so every segment uses exactly what was tuned. Writes ``--out`` (``.npz``: ``raw`` and one
``residual_<c>`` per controller, float32; the mirror position is ``raw - residual``) and
the same path with ``.csv``: that segment's metric rows (``metrics.metric_rows``).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)

#: predictor arrays in this order first; any other array name follows, sorted
PREDICTOR_ORDER = ("persistence", "linear", "patchmlp", "oracle")
#: tolerance of the closed loop's settling after the warm-up switch
SETTLE_TOL = 1e-3


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate the traditional PID, the predictive PIDs and the feedforward on one segment",
        description=__doc__,
    )
    add_config_argument(p)
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--forecasts", required=True, help="forecasts of the segment (results/<name>/forecasts/<id>.npz)")
    p.add_argument("--control-dir", required=True, help="folder with pid.json and feedforward.npz (tune stage)")
    p.add_argument("--segment", required=True, help="segment id")
    p.add_argument("--out", required=True, help="output .npz (the metric rows go to the same path with .csv)")
    p.set_defaults(func=run)


def run(args) -> int:
    out = main(load_config(args.config), args.index, args.forecasts, args.control_dir, args.segment, args.out)
    for path in out.values():
        print(path)
    return 0


def _hours_between(start: str, ref: str) -> float:
    import pandas as pd

    a, b = pd.to_datetime(start, errors="coerce", utc=True), pd.to_datetime(ref, errors="coerce", utc=True)
    if pd.isna(a) or pd.isna(b):
        return float("nan")
    return float((a - b).total_seconds() / 3600.0)


def read_forecasts(path: str | Path, n: int) -> tuple[dict, int]:
    """Predictor arrays ``(2, n)`` (float64, in :data:`PREDICTOR_ORDER`) and ``warmup`` of a forecasts file."""
    import numpy as np

    from ..errors import DataError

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


def simulate_segment(xy, ts, gains, timing, mirror, forecasts: dict, warmup: int, feedforward=None) -> dict:
    """All controllers on one segment: ``{"refs", "mirrors", "residuals", "controllers", "valid_from"}``.

    Plain arrays in, plain arrays out (float64, ``(2, n)`` each); no files.
    """
    import numpy as np

    from ..control.closed_loop import ServoLoop
    from ..control.feedforward import mirror_filter
    from ..control.pid import pid_tf
    from ..errors import DataError

    n = xy.shape[1]
    loop = ServoLoop(mirror, pid_tf(gains, ts))
    settle = loop.settling_samples(SETTLE_TOL, cap=max(n // 10, 1))
    valid_from = int(warmup) + max(0, -timing.lead) + settle
    if valid_from >= n - 1:
        raise DataError(f"segment of {n} samples: valid_from={valid_from} (warmup {warmup} + settle {settle}) leaves none")
    refs = {"traditional": timing.delayed(xy)}
    switch = int(warmup) + max(0, -timing.lead)
    for name, f in forecasts.items():
        r = timing.predictive_reference(f)
        r[:, :switch] = refs["traditional"][:, :switch]
        bad = ~np.isfinite(r)
        r[bad] = refs["traditional"][bad]
        refs[name] = r
    names = list(refs)
    stacked = np.stack([refs[c] for c in names])  # (C, 2, n)
    m_all = loop.simulate_mirror(stacked)
    mirrors = {c: m_all[i] for i, c in enumerate(names)}
    if feedforward is not None:
        u = feedforward.command(xy)
        refs["feedforward"] = u
        mirrors["feedforward"] = mirror_filter(u, mirror)  # = feedforward.mirror(xy, mirror), u computed once
        names.append("feedforward")
    residuals = {c: xy - mirrors[c] for c in names}
    return {"refs": refs, "mirrors": mirrors, "residuals": residuals, "controllers": names, "valid_from": valid_from,
            "settle": settle}


def main(
    cfg: dict | str,
    index: str | Path,
    forecasts: str | Path,
    control_dir: str | Path,
    segment: str,
    out: str | Path,
) -> dict:
    """Simulate every controller on ``segment``; write ``out`` (.npz) and its ``.csv``; return the paths."""
    import json
    import time

    import numpy as np
    import pandas as pd

    from ..control.feedforward import FeedforwardFIR
    from ..control.mirror import mirror_tf
    from ..control.pid import PIDGains
    from ..control.timing import TimingModel
    from ..data.segments import read_index, read_segment
    from ..errors import ConfigError, DataError
    from ..io import write_csv, write_npz

    cfg = load_config(cfg)
    control_dir = Path(control_dir)
    pid_path = control_dir / "pid.json"
    if not pid_path.is_file():
        raise DataError(f"{pid_path}: PID file not found (run the tune stage first)")
    info = json.loads(pid_path.read_text())
    idx = read_index(index)
    rows = idx[idx["segment_id"] == str(segment)]
    if rows.empty:
        raise DataError(f"{index}: no segment {segment!r}")
    row = rows.iloc[0]
    seg = read_segment(row["path"], row)
    train_row = idx[idx["role"] == "train"].iloc[0]
    ts = seg.ts
    tinfo = info["timing"]
    if not np.isclose(ts, float(tinfo["ts"]), rtol=1e-6):
        raise ConfigError(f"{pid_path}: tuned at ts={tinfo['ts']} s, segment {segment} has ts={ts} s")
    timing = TimingModel.from_dict({**tinfo, "ts": ts}).check()
    horizon_cfg = cfg.get("model", {}).get("horizon", timing.horizon)
    if int(horizon_cfg) != timing.horizon:
        raise ConfigError(f"model.horizon={horizon_cfg} but {pid_path} was tuned with horizon={timing.horizon}")
    mirror = mirror_tf(info["mirror"]["f_hz"], info["mirror"]["zeta"], ts)
    gains = PIDGains.from_dict(info)
    ff_path = control_dir / "feedforward.npz"
    ff = FeedforwardFIR.load(ff_path) if ff_path.is_file() else None
    if ff is not None and (ff.L != timing.latency_samples or not np.isclose(ff.ts, ts, rtol=1e-6)):
        raise ConfigError(f"{ff_path}: fitted with L={ff.L}, ts={ff.ts}; segment needs L={timing.latency_samples}, ts={ts}")
    if ff is None:
        log.warning("%s not found: no feedforward controller", ff_path)

    xy = seg.xy
    fc, warmup = read_forecasts(forecasts, xy.shape[1])
    t0 = time.perf_counter()
    sim = simulate_segment(xy, ts, gains, timing, mirror, fc, warmup, ff)
    t_sim = time.perf_counter() - t0
    names = sim["controllers"]
    log.info("segment %s: %d controllers on %d samples in %.3f s (valid_from %d)", segment, len(names),
             xy.shape[1], t_sim, sim["valid_from"])

    arrays = {"raw": xy.astype(np.float32)}
    for c in names:
        # residuals only: the mirror position is raw - residual, the references are the
        # delayed raw signal and the forecasts (forecasts/<id>.npz); 1.5 GB instead of 4 GB
        arrays[f"residual_{c}"] = sim["residuals"][c].astype(np.float32)
    out = Path(out)
    write_npz(out, **arrays, controllers=np.array(names), valid_from=np.int64(sim["valid_from"]), ts=np.float64(ts))

    from ..metrics import metric_rows

    hours = _hours_between(seg.start_time, str(train_row["start_time"]))
    metric = metric_rows(
        seg.segment_id, seg.start_time, hours, xy, sim["residuals"], sim["valid_from"],
        int(cfg.get("metrics", {}).get("fwhm_bins", 200)),
    )
    csv = out.with_suffix(".csv")
    write_csv(csv, pd.DataFrame(metric))
    return {"npz": out, "csv": csv}

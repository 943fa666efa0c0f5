"""Stage ``tune``: PID gains, control-aware feedforward and its sensitivity, once, on the training segment.

Writes into ``--out-dir`` (``results/<name>/control``):

* ``pid.json``: ``kp, ki, kd`` (eq. 1) for ``control.sensing`` (``sensing``), ``tuned``,
  ``margins`` (gain / phase / delay margins of ``C G`` upstream, ``C D G`` downstream: the
  delay inside the loop), ``train_rms`` / ``raw_rms`` per axis, ``by_sensing`` (the same
  for both sensings: gains, margins, ``stable``), ``noise_floor`` (white-noise std per axis
  measured from the training spectrum, ``control.noise``), ``timing`` (ts, delay_ms,
  model_latency_ms, horizon, lead and derived sample counts), ``mirror`` (f_hz, zeta: the
  model every controller is designed with), ``initial`` (loop start), optimiser info. The
  simulate stage reads its timing from here.
* ``feedforward.npz``: the FIR per axis (``h (2, taps)``, ``L``) fitted on the whole
  training segment.
* ``feedforward_sensitivity.csv``: fitted on the first 80 % of the training segment with
  a mirror model whose f / zeta are off by ``control.feedforward.mismatch_pct``, evaluated
  on the last 20 % (unseen samples) with the true mirror. ``--sensitivity no`` leaves it out,
  ``--sensitivity only`` writes only it (the workflow's ``feedforward_sensitivity`` job, which
  runs beside the simulate batches instead of before them).

With ``control.pid.tune: false`` the config's gains are used as they are (checked for a
stable loop in ``control.sensing``; the other sensing's loop is reported, stable or not). ``control.use_measured_latency: true`` needs ``--model-latency-ms`` (the
bench stage's measured streaming latency).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "tune",
        help="tune the PID, fit the control-aware feedforward and its sensitivity on the training segment",
        description=__doc__,
    )
    add_config_argument(p)
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--out-dir", required=True, help="control folder (e.g. results/synthetic/control)")
    p.add_argument(
        "--sensitivity", choices=["yes", "no", "only"], default="yes",
        help="feedforward_sensitivity.csv: with the rest (yes), not (no), or only it, from the pid.json already in "
             "--out-dir (only: the workflow runs it as its own job, off the path to the simulate jobs)",
    )
    p.add_argument(
        "--model-latency-ms",
        type=float,
        default=None,
        help="measured model latency in ms (overrides control.model_latency_ms; needed for use_measured_latency)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    if args.sensitivity == "only":
        out = sensitivity_main(load_config(args.config), args.index, args.out_dir)
    else:
        out = main(load_config(args.config), args.index, args.out_dir, model_latency_ms=args.model_latency_ms,
                   sensitivity=args.sensitivity == "yes")
    for path in out.values():
        print(path)
    return 0


def timing_from_config(cfg: dict, ts: float, model_latency_ms: float | None = None):
    """The checked :class:`TimingModel` of a validated config (``control`` and ``model.horizon``) at ``ts``."""
    from ..control.timing import TimingModel
    from ..errors import ConfigError

    ctl = cfg["control"]
    latency = ctl["model_latency_ms"]
    if model_latency_ms is not None:
        latency = float(model_latency_ms)
    elif ctl["use_measured_latency"]:
        raise ConfigError(
            "control.use_measured_latency is true: pass --model-latency-ms (the bench stage's streaming p99)"
        )
    return TimingModel(
        ts=ts,
        delay_ms=ctl["delay_ms"],
        model_latency_ms=latency,
        horizon=cfg["model"]["horizon"],
        lead=ctl["lead"],
    ).check()


def sensitivity_table(cfg: dict, xy, ts: float, L: int):
    """``feedforward_sensitivity.csv`` of the training minute ``xy``: fitted on its first
    ``sensitivity_fit_fraction``, evaluated on the rest (:func:`control.feedforward.feedforward_sensitivity`)."""
    from ..control.feedforward import feedforward_sensitivity

    ctl = cfg["control"]
    ff_cfg = ctl["feedforward"]
    n_fit = int(round(ff_cfg["sensitivity_fit_fraction"] * xy.shape[1]))
    return feedforward_sensitivity(xy[:, :n_fit], xy[:, n_fit:], float(ctl["mirror"]["f_hz"]),
                                   float(ctl["mirror"]["zeta"]), ts, L, int(ff_cfg["taps"]), float(ff_cfg["ridge"]),
                                   ff_cfg["mismatch_pct"])


def sensitivity_main(cfg: dict | str, index: str | Path, out_dir: str | Path) -> dict:
    """Only ``feedforward_sensitivity.csv``, with the latency of ``out_dir/pid.json`` (tuned before)."""
    from ..control.registry import read_pid_info
    from ..data.segments import read_index, train_segment
    from ..io import write_csv

    cfg = load_config(cfg)
    out_dir = Path(out_dir)
    L = int(read_pid_info(out_dir / "pid.json")["timing"]["latency_samples"])
    seg = train_segment(read_index(index))
    path = out_dir / "feedforward_sensitivity.csv"
    write_csv(path, sensitivity_table(cfg, seg.xy, seg.ts, L))
    return {"sensitivity": path}


def main(cfg: dict | str, index: str | Path, out_dir: str | Path, model_latency_ms: float | None = None,
         sensitivity: bool = True) -> dict:
    """Tune / fit on the training segment of ``index`` (and, with ``sensitivity``, the sensitivity
    table); return the paths written."""
    import time

    import numpy as np

    from ..control.downstream import noise_floor_std
    from ..control.feedforward import fit_feedforward
    from ..control.mirror import mirror_tf
    from ..control.pid import PIDGains
    from ..control.tuning import pid_by_sensing
    from ..data.segments import read_index, train_segment
    from ..io import write_csv, write_json

    cfg = load_config(cfg)
    ctl = cfg["control"]
    pid_cfg, ff_cfg = ctl["pid"], ctl["feedforward"]
    sensing = ctl["sensing"]
    out_dir = Path(out_dir)
    seg = train_segment(read_index(index))
    ts, xy = seg.ts, seg.xy
    timing = timing_from_config(cfg, ts, model_latency_ms)
    f_hz, zeta = float(ctl["mirror"]["f_hz"]), float(ctl["mirror"]["zeta"])
    G = mirror_tf(f_hz, zeta, ts)
    x0 = PIDGains(pid_cfg["kp"], pid_cfg["ki"], pid_cfg["kd"])
    skip = min(int(round(pid_cfg["tune_skip_s"] / ts)), xy.shape[1] // 10)

    t0 = time.perf_counter()
    by_sensing = pid_by_sensing(
        xy, ts, G, timing, x0, skip, tune=pid_cfg["tune"], sensing=sensing,
        starts=pid_cfg["starts"], maxiter=pid_cfg["maxiter"], max_pole_radius=pid_cfg["max_pole_radius"],
        min_stability_margin=float(pid_cfg["min_stability_margin"]),
    )
    result = by_sensing[sensing]
    t_pid = time.perf_counter() - t0
    for s, r in by_sensing.items():
        m = r.margins
        log.info(
            "PID %s %s: kp=%.4g ki=%.4g kd=%.4g s, %s, GM=%.2f dB, PM=%.1f deg, delay margin %.3g ms, "
            "train RMS x/y %s (raw %.4g/%.4g)", s, "tuned" if r.tuned else "fixed", r.gains.kp, r.gains.ki,
            r.gains.kd, "stable" if r.stable else "UNSTABLE", m["gain_margin_db"], m["phase_margin_deg"],
            m["delay_margin_s"] * 1e3, "/".join(f"{v:.4g}" for v in r.train_rms), *r.raw_rms,
        )
    log.info("PID tuning for %s in %.1f s", ", ".join(by_sensing), t_pid)

    taps, ridge = int(ff_cfg["taps"]), float(ff_cfg["ridge"])
    L = timing.latency_samples
    ff = fit_feedforward(xy, G, L, taps, ridge)
    ff.f_hz, ff.zeta = f_hz, zeta
    ff_res = ff.residual(xy, G)[:, skip:]
    ff_rms = np.sqrt(np.mean((ff_res - ff_res.mean(axis=1, keepdims=True)) ** 2, axis=1))
    log.info("feedforward: L=%d taps=%d, train RMS x/y %.4g/%.4g", L, taps, *ff_rms)

    floor = noise_floor_std(xy[:, skip:], ts, ctl["noise"]["floor_band"])
    log.info("noise floor (median PSD above %.2f x Nyquist): std x/y %.4g/%.4g", ctl["noise"]["floor_band"], *floor)

    info = result.to_dict()
    info.update(
        by_sensing={s: r.to_dict() for s, r in by_sensing.items()},
        noise_floor=[float(v) for v in floor],
        timing=timing.to_dict(),
        mirror={"f_hz": f_hz, "zeta": zeta},
        initial="steady",
        train_segment=seg.segment_id,
        train_start_time=seg.start_time,
        tune_skip_samples=skip,
        tune_seconds=t_pid,
        feedforward={"L": L, "taps": taps, "ridge": ridge, "train_rms": [float(v) for v in ff_rms]},
    )
    paths = {"pid": out_dir / "pid.json", "feedforward": out_dir / "feedforward.npz"}
    write_json(paths["pid"], info)
    ff.save(paths["feedforward"])
    if sensitivity:
        paths["sensitivity"] = out_dir / "feedforward_sensitivity.csv"
        write_csv(paths["sensitivity"], sensitivity_table(cfg, xy, ts, L))
    return paths

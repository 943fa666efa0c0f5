"""Stage ``tune``: PID gains, control-aware feedforward and its sensitivity, once, on the training segment.

Writes into ``--out-dir`` (``results/<name>/control``):

* ``pid.json``: ``kp, ki, kd`` (eq. 1), ``tuned``, ``margins`` (gain / phase margins of
  ``C G``), ``train_rms`` / ``raw_rms`` per axis, ``timing`` (ts, delay_ms,
  model_latency_ms, horizon, lead and derived sample counts), ``mirror`` (f_hz, zeta),
  ``initial`` (loop start), optimiser info. The simulate stage reads its timing from here.
* ``feedforward.npz``: the FIR per axis (``h (2, taps)``, ``L``) fitted on the whole
  training segment.
* ``feedforward_sensitivity.csv``: fitted on the first 80 % of the training segment with
  a mirror model whose f / zeta are off by ``control.feedforward.mismatch_pct``, evaluated
  on the last 20 % (unseen samples) with the true mirror.

With ``control.pid.tune: false`` the config's gains are used as they are (checked for a
stable loop). ``control.use_measured_latency: true`` needs ``--model-latency-ms`` (the
bench stage's measured streaming latency).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)

#: samples ignored at the start of the training segment by the tuner (seconds)
TUNE_SKIP_S = 0.05
#: fraction of the training segment that fits the sensitivity study's feedforward
SENSITIVITY_FIT_FRACTION = 0.8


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
        "--model-latency-ms",
        type=float,
        default=None,
        help="measured model latency in ms (overrides control.model_latency_ms; needed for use_measured_latency)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    out = main(load_config(args.config), args.index, args.out_dir, model_latency_ms=args.model_latency_ms)
    for path in out.values():
        print(path)
    return 0


def timing_from_config(cfg: dict, ts: float, model_latency_ms: float | None = None):
    """The checked :class:`TimingModel` of a config (``control`` and ``model.horizon``) at ``ts``."""
    from ..control.timing import TimingModel
    from ..errors import ConfigError

    ctl = cfg.get("control", {})
    latency = ctl.get("model_latency_ms", 0.3)
    if model_latency_ms is not None:
        latency = float(model_latency_ms)
    elif ctl.get("use_measured_latency", False):
        raise ConfigError(
            "control.use_measured_latency is true: pass --model-latency-ms (the bench stage's streaming p99)"
        )
    return TimingModel(
        ts=ts,
        delay_ms=ctl.get("delay_ms", 0.6),
        model_latency_ms=latency,
        horizon=cfg.get("model", {}).get("horizon", 5),
        lead=ctl.get("lead", 0),
    ).check()


def main(cfg: dict | str, index: str | Path, out_dir: str | Path, model_latency_ms: float | None = None) -> dict:
    """Tune / fit on the training segment of ``index``; return the paths written."""
    import time

    import numpy as np

    from ..control.feedforward import feedforward_sensitivity, fit_feedforward
    from ..control.mirror import mirror_tf
    from ..control.pid import PIDGains
    from ..control.tuning import evaluate_pid, tune_pid
    from ..data.segments import read_index, train_segment
    from ..io import write_csv, write_json

    cfg = load_config(cfg)
    ctl = cfg.get("control", {})
    out_dir = Path(out_dir)
    seg = train_segment(read_index(index))
    ts, xy = seg.ts, seg.xy
    timing = timing_from_config(cfg, ts, model_latency_ms)
    f_hz = float(ctl.get("mirror", {}).get("f_hz", 200.0))
    zeta = float(ctl.get("mirror", {}).get("zeta", 0.35))
    G = mirror_tf(f_hz, zeta, ts)
    pid_cfg = ctl.get("pid", {})
    x0 = PIDGains(pid_cfg.get("kp", 0.5), pid_cfg.get("ki", 0.05), pid_cfg.get("kd", 0.0))
    skip = min(int(round(TUNE_SKIP_S / ts)), xy.shape[1] // 10)

    t0 = time.perf_counter()
    if pid_cfg.get("tune", True):
        result = tune_pid(
            xy, ts, G, timing, x0=x0, valid_from=skip,
            min_stability_margin=float(pid_cfg.get("min_stability_margin", 0.5)),
        )
    else:
        result = evaluate_pid(xy, ts, G, timing, x0, valid_from=skip, tuned=False)
    t_pid = time.perf_counter() - t0
    log.info(
        "PID %s: kp=%.4g ki=%.4g kd=%.4g s, GM=%.2f dB, PM=%.1f deg, train RMS x/y %.4g/%.4g (raw %.4g/%.4g), %.1f s",
        "tuned" if result.tuned else "fixed", result.gains.kp, result.gains.ki, result.gains.kd,
        result.margins["gain_margin_db"], result.margins["phase_margin_deg"], *result.train_rms, *result.raw_rms, t_pid,
    )

    taps = int(ctl.get("feedforward", {}).get("taps", 64))
    ridge = float(ctl.get("feedforward", {}).get("ridge", 1e-6))
    L = timing.latency_samples
    ff = fit_feedforward(xy, G, L, taps, ridge)
    ff.f_hz, ff.zeta = f_hz, zeta
    ff_res = ff.residual(xy, G)[:, skip:]
    ff_rms = np.sqrt(np.mean((ff_res - ff_res.mean(axis=1, keepdims=True)) ** 2, axis=1))
    log.info("feedforward: L=%d taps=%d, train RMS x/y %.4g/%.4g", L, taps, *ff_rms)

    n_fit = int(round(SENSITIVITY_FIT_FRACTION * xy.shape[1]))
    sens = feedforward_sensitivity(
        xy[:, :n_fit], xy[:, n_fit:], f_hz, zeta, ts, L, taps, ridge,
        ctl.get("feedforward", {}).get("mismatch_pct", [-10, -5, 5, 10]),
    )

    info = result.to_dict()
    info.update(
        timing=timing.to_dict(),
        mirror={"f_hz": f_hz, "zeta": zeta},
        initial="steady",
        train_segment=seg.segment_id,
        train_start_time=seg.start_time,
        tune_skip_samples=skip,
        tune_seconds=t_pid,
        feedforward={"L": L, "taps": taps, "ridge": ridge, "train_rms": [float(v) for v in ff_rms]},
    )
    paths = {
        "pid": out_dir / "pid.json",
        "feedforward": out_dir / "feedforward.npz",
        "sensitivity": out_dir / "feedforward_sensitivity.csv",
    }
    write_json(paths["pid"], info)
    ff.save(paths["feedforward"])
    write_csv(paths["sensitivity"], sens)
    return paths

"""Benchmark: the plain and the fast way of every heavy step, side by side in one run.

Sections (each reports both ways and their ratio; medians over ``repeats`` runs):

* ``batch_inference``: every window of one 60 s segment through the paper's Patch-MLP
  (random weights): :func:`infer.predict_windows_plain` vs
  :func:`fast_infer.predict_windows_fast` (FFT overlap-save).
* ``training``: windows per second of the plain and the fast trainer
  (:func:`train.train_patchmlp`, one epoch on a shortened series; the epoch time includes
  the validation pass), extrapolated to a paper epoch (~196,700 windows) and 50 epochs;
  and the headline, time to quality (:func:`bench_time_to_quality`): both trainers with
  the pipeline's model settings on the full training minute, ``model.threads`` threads,
  wall time until the validation MSE first reaches the linear predictor's and the plain
  trainer's best.
* ``streaming``: one thread, >= 100,000 samples: latency (time in ``push``) and compute per
  sample (``push + background``) of :class:`streaming.StreamingPredictor`, against the
  plain per-sample ``512 x 4000`` matrix-vector product (numpy and torch).
* ``controller``: one minute through the servo loop: transfer functions (``lfilter``) vs
  the explicit per-sample loop (:mod:`control.closed_loop`).
* ``round_trip`` (optional, ``bundles_of``): every exported controller bundle served over
  loopback ZeroMQ (:mod:`deploy.replay`), a beam-like series replayed one frame per ``Ts``:
  round trip p50 / p99 / p99.9, frames over ``Ts``, and the service's compute p99 per frame.
* ``workflow`` (optional): the whole default workflow, ``snakemake --cores 2`` from empty
  results, wall time and peak RSS of the children.

Timings depend on the machine and its load: ``machine`` records CPU, cores, library
versions, threads and the load average before and after.
"""

from __future__ import annotations

import logging
import os
import platform
import resource
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import numpy as np

from . import io
from .config import load_config, schema_default
from .errors import ConfigError

log = logging.getLogger(__name__)

#: windows per training epoch in the paper's setting (80 % of a 60 s minute at 0.244 ms)
PAPER_EPOCH_WINDOWS = 196_700
PAPER_EPOCHS = 50
#: seed of the synthetic twin whose segments the training and adaptation sections use (the schema's)
TWIN_SEED = schema_default("data.synthetic.seed")


# ----------------------------------------------------------------------------- helpers
def machine_facts(threads: int) -> dict:
    import scipy
    import torch

    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        usable = os.cpu_count()
    return {
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "usable_cores": usable,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "torch_threads_batch": int(threads),
        "torch_threads_streaming": 1,
        "load_average_start": list(os.getloadavg()),
    }


def _median(xs) -> float:
    return float(np.median(np.asarray(xs, dtype=float)))


def _ratio(slow: float, fast: float) -> float | None:
    return float(slow / fast) if fast and fast > 0 else None


def _ratio_t(plain: dict, fast: dict, target: str) -> float | None:
    """plain / fast time to ``target``; None where either never reached it."""
    a, b = plain["time_to"][target]["seconds"], fast["time_to"][target]["seconds"]
    return None if a is None or b is None else _ratio(a, b)


def _series(n: int, seed: int = 0) -> np.ndarray:
    """A beam-like test series (2, n): random walk plus two lines (physical units, um)."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    walk = np.cumsum(rng.standard_normal((2, n)), axis=1) * 0.05
    lines = np.stack([np.sin(2 * np.pi * 0.0049 * k), np.cos(2 * np.pi * 0.0113 * k)])
    return walk + lines + 0.1 * rng.standard_normal((2, n))


def _model_config(cfg: dict, quick: bool):
    """The Patch-MLP config of the validated ``cfg``'s ``model`` section (``quick``: small sizes)."""
    from .model.patch_mlp import PatchMLPConfig

    known = {f.name for f in fields(PatchMLPConfig)}
    d = {k: v for k, v in cfg["model"].items() if k in known}
    if quick:
        d.update(window=200, patch=20, d_model=32, hidden=[64, 16], chunk=256, batch_size=64)
    return PatchMLPConfig.from_dict(d)


def _ts(cfg: dict) -> float:
    """Sample period (s) of the validated ``cfg``'s synthetic twin."""
    return float(cfg["data"]["synthetic"]["ts_ms"]) * 1e-3


def _plain_batch(model, scaled):
    try:
        from .model.infer import predict_windows_plain
    except ImportError:  # pragma: no cover - written by another developer
        return None
    return predict_windows_plain(model, scaled)


# ----------------------------------------------------------------------------- sections
def bench_batch(model, n: int, repeats: int) -> dict:
    from .model.fast_infer import predict_windows_fast

    scaled = np.random.default_rng(1).random((model.cfg.channels, n)).astype(np.float32)
    plain_t, fast_t, plain, fast = [], [], None, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        fast = predict_windows_fast(model, scaled)
        fast_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        plain = _plain_batch(model, scaled)
        plain_t.append(time.perf_counter() - t0)
        if plain is None:
            return {"skipped": "model/infer.py (plain path) not available", "fast_s": _median(fast_t)}
    res = {
        "n_samples": int(n),
        "n_windows": int(fast.shape[1]),
        "plain_s": _median(plain_t),
        "fast_s": _median(fast_t),
        "plain_runs_s": plain_t,
        "fast_runs_s": fast_t,
        "max_abs_diff_scaled": float(np.max(np.abs(plain - fast))),
    }
    res["speedup"] = _ratio(res["plain_s"], res["fast_s"])
    return res


def bench_training(mcfg, ts: float, n: int, repeats: int, threads: int) -> dict:
    try:
        from .model.train import train_patchmlp
    except ImportError as exc:  # pragma: no cover - written by another developer
        return {"skipped": f"model/train.py not available ({exc})"}
    from .model.patch_mlp import PatchMLPConfig

    xy = _series(n, seed=2)
    out: dict = {"n_samples": int(n), "epochs": 1, "threads": int(threads), "note": "epoch time includes validation"}
    for trainer in ("plain", "fast"):
        c = PatchMLPConfig.from_dict({**mcfg.to_dict(), "epochs": 1, "trainer": trainer})
        wps = []
        for _ in range(repeats):
            res = train_patchmlp(xy, ts, c, threads=threads, device="cpu", progress=False)
            h = res.history
            wps.append(h["n_train_windows"] / h["epoch_seconds"][0])
        out[trainer] = {
            "n_train_windows": int(h["n_train_windows"]),
            "windows_per_s": _median(wps),
            "runs_windows_per_s": wps,
            "paper_epoch_s": PAPER_EPOCH_WINDOWS / _median(wps),
            "paper_50_epochs_s": PAPER_EPOCHS * PAPER_EPOCH_WINDOWS / _median(wps),
        }
    out["speedup"] = _ratio(out["fast"]["windows_per_s"], out["plain"]["windows_per_s"])
    return out


def _first_reach(points: list[tuple[float, float]], target: float) -> dict:
    """First (seconds, epoch) at which the validation MSE is <= ``target``; None where never."""
    for epoch, (t, v) in enumerate(points):
        if v <= target:
            return {"seconds": float(t), "epoch": epoch}
    return {"seconds": None, "epoch": None}


def bench_time_to_quality(cfg: dict, mcfg, threads: int, seconds: float = 60.0, seed: int = TWIN_SEED) -> dict:
    """Wall time until the validation MSE first reaches a target, plain and fast trainer side by side.

    Data: the first ``seconds`` of the synthetic twin's training segment (60: the paper's
    full minute). Both trainers run ``mcfg`` (the pipeline's init, epochs and schedule)
    with ``threads`` torch threads. Targets: the linear predictor's validation MSE (fitted
    here with the config's ``linear`` orders and ridge, same split) and the plain trainer's
    best. Time counts from the trainer's start (scaling, the warm start's LS fit, the
    epoch-0 validation) to the end of the first validation pass at or below the target;
    epoch 0 is the initial weights.
    """
    from .data.synthetic import SyntheticParams, generate_segment
    from .forecast.linear import LinearForecaster
    from .model.patch_mlp import PatchMLPConfig
    from .model.train import train_patchmlp

    seg = generate_segment(SyntheticParams(seed=seed), 0)
    n = min(seg.n_samples, int(round(seconds / seg.ts)))
    xy = seg.xy[:, :n]
    lin_cfg = cfg["linear"]
    t0 = time.perf_counter()
    lin = LinearForecaster(mcfg.horizon, orders=lin_cfg["orders"], ridge=float(lin_cfg["ridge"]), window=mcfg.window,
                           val_fraction=mcfg.val_fraction).fit(xy)
    out: dict = {
        "seconds": n * seg.ts, "n_samples": int(n), "threads": int(threads), "epochs": int(mcfg.epochs),
        "init": mcfg.init, "lr": mcfg.finetune_lr if mcfg.init == "linear" else mcfg.lr,
        "lr_schedule": mcfg.lr_schedule, "chunk": mcfg.chunk, "batch_size": mcfg.batch_size,
        "linear": {"val_mse": float(lin.val_mse.min()), "order": int(lin.order), "fit_s": time.perf_counter() - t0},
        "load_average_start": list(os.getloadavg()),
    }
    for trainer in ("plain", "fast"):
        c = PatchMLPConfig.from_dict({**mcfg.to_dict(), "trainer": trainer})
        h = train_patchmlp(xy, seg.ts, c, threads=threads, device="cpu", progress=False).history
        points = [(h["init_elapsed_s"], h["init_val_loss"]), *zip(h["elapsed_s"], h["val_loss"])]
        out[trainer] = {
            "init_val_mse": h["init_val_loss"],
            "best_val_mse": h["best_val_loss"],
            "best_epoch": h["best_epoch"],
            "total_s": h["total_seconds"],
            "val_mse_per_epoch": h["val_loss"],
            "elapsed_s_per_epoch": h["elapsed_s"],
            "init_elapsed_s": h["init_elapsed_s"],
            "points": points,
        }
        log.info("bench: time to quality, %s trainer: best val %.4e (linear %.4e) at epoch %d, %.0f s", trainer,
                 h["best_val_loss"], out["linear"]["val_mse"], h["best_epoch"], h["total_seconds"])
    targets = {"linear": out["linear"]["val_mse"], "plain_best": out["plain"]["best_val_mse"]}
    out["targets"] = targets
    for trainer in ("plain", "fast"):
        out[trainer]["time_to"] = {k: _first_reach(out[trainer]["points"], v) for k, v in targets.items()}
    out["load_average_end"] = list(os.getloadavg())
    return out


def bench_training_quality(mcfg, seconds: float, epochs: int, threads: int, seed: int = TWIN_SEED) -> dict:
    """Plain vs fast trainer on the same data: best validation MSE and wall time, side by side.

    Data: the first ``seconds`` of the synthetic twin's training segment (the paper's
    minute makes the plain trainer take about an hour on 2 cores; a shorter stretch keeps
    the comparison affordable while using the paper's model, split and epochs).
    """
    from .data.synthetic import SyntheticParams, generate_segment
    from .model.patch_mlp import PatchMLPConfig
    from .model.train import train_patchmlp

    seg = generate_segment(SyntheticParams(seed=seed), 0)
    n = int(round(seconds / seg.ts))
    xy = seg.xy[:, :n]
    out: dict = {"seconds": float(seconds), "n_samples": int(n), "epochs": int(epochs), "threads": int(threads)}
    for trainer in ("plain", "fast"):
        c = PatchMLPConfig.from_dict({**mcfg.to_dict(), "epochs": int(epochs), "trainer": trainer})
        h = train_patchmlp(xy, seg.ts, c, threads=threads, device="cpu", progress=False).history
        out[trainer] = {
            "best_val_mse": h["best_val_loss"],
            "best_epoch": h["best_epoch"],
            "total_s": h["total_seconds"],
            "val_mse_per_epoch": h["val_loss"],
        }
        log.info("bench: %s trainer: best val %.3e at epoch %d, %.0f s", trainer, h["best_val_loss"],
                 h["best_epoch"], h["total_seconds"])
    out["val_mse_ratio_fast_over_plain"] = out["fast"]["best_val_mse"] / out["plain"]["best_val_mse"]
    out["speedup"] = _ratio(out["plain"]["total_s"], out["fast"]["total_s"])
    return out


def bench_simulation(results_dir: str | os.PathLike, cfg: dict) -> dict:
    """Simulate every test segment of a finished run and evaluate them, in one process.

    The library calls the per-segment jobs make (:func:`simulation.simulate_segment` on the
    run's own forecasts and tuned PID, :func:`evaluation.evaluate_tables`), without their
    process start-up and file writes.
    """
    import pandas as pd

    from .data.segments import read_index, read_segment
    from .evaluation import evaluate_tables
    from .simulation import read_forecasts, segment_metric_rows, simulate_segment

    cfg = load_config(cfg)
    results = Path(results_dir)
    index = read_index(results / "data" / "index.csv")
    train_start = str(index.loc[index["role"] == "train", "start_time"].iloc[0])
    test = index[index["role"] == "test"]
    rows = []
    t0 = time.perf_counter()
    for _, r in test.iterrows():
        seg = read_segment(r["path"], r)
        fc, warmup = read_forecasts(results / "forecasts" / f"{seg.segment_id}.npz", seg.xy.shape[1])
        sim = simulate_segment(cfg, seg, fc, warmup, results / "control", results / "models")
        rows += segment_metric_rows(seg, sim, train_start, int(cfg["metrics"]["fwhm_bins"]))
    t1 = time.perf_counter()
    evaluate_tables(cfg, index, pd.DataFrame(rows))
    t2 = time.perf_counter()
    n = len(test)
    return {"results_dir": str(results), "n_segments": n, "simulate_s": t1 - t0, "evaluate_s": t2 - t1,
            "total_s": t2 - t0, "per_segment_s": (t1 - t0) / max(1, n)}


def _stream_stats(res: dict, first: int, ts: float | None = None) -> dict:
    """Latency and compute percentiles (ms); with ``ts``, how often compute overran the sample period."""
    lat = res["latency_s"][first:] * 1e3
    comp = res["compute_s"][first:] * 1e3
    extra = {} if ts is None else {"deadline_ms": ts * 1e3,
                                   "over_deadline_fraction": float(np.mean(comp > ts * 1e3))}
    return {**extra,
        "steps": int(lat.size),
        "latency_p50_ms": float(np.percentile(lat, 50)),
        "latency_p99_ms": float(np.percentile(lat, 99)),
        "latency_p999_ms": float(np.percentile(lat, 99.9)),
        "latency_max_ms": float(lat.max()),
        "compute_mean_ms": float(comp.mean()),
        "compute_p50_ms": float(np.percentile(comp, 50)),
        "compute_p99_ms": float(np.percentile(comp, 99)),
        "compute_p999_ms": float(np.percentile(comp, 99.9)),
        "compute_max_ms": float(comp.max()),
    }


def bench_streaming(model, steps: int, plain_steps: int, direct_taps: int = 16, ts: float | None = None,
                    feedforward_lag: int | None = None) -> dict:
    """Streaming latency and compute of the partitioned predictor vs the plain matvecs, one thread.

    ``ts``: the sample period, the compute deadline. ``feedforward_lag``: also stream the
    neural feedforward (the same architecture with output offset ``L``) for ``plain_steps``.
    """
    import torch

    from .model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig
    from .model.streaming import PlainStreamingPredictor, StreamingPredictor, limit_blas_threads, timed_stream

    torch_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    blas = limit_blas_threads(1)
    try:
        n_taps = model.cfg.window
        warm = n_taps - 1
        xy = _series(warm + steps, seed=3)
        scaler = MinMaxScaler.fit(xy)
        sp = StreamingPredictor(model, scaler, direct_taps=direct_taps)
        fast = timed_stream(sp, xy)
        res = {"one_thread": True, "blas_threads_set": len(blas) > 0, "direct_taps": sp.direct_taps}
        res["levels"] = [
            {"taps": [lv.lo, lv.hi], "block": lv.bs, "method": "fft" if lv.use_fft else "matmul"} for lv in sp.levels
        ]
        res["partitioned"] = _stream_stats(fast, warm, ts)
        if feedforward_lag is not None:
            torch.manual_seed(1)
            net = PatchMLP(PatchMLPConfig.from_dict({**model.cfg.to_dict(), "horizon": int(feedforward_lag)})).eval()
            nf = timed_stream(StreamingPredictor(net, scaler, direct_taps=direct_taps), xy[:, : warm + plain_steps])
            res["neural_feedforward"] = {"lag": int(feedforward_lag), **_stream_stats(nf, warm, ts)}
        short = xy[:, : warm + plain_steps]
        for backend in ("numpy", "torch"):
            plain = timed_stream(PlainStreamingPredictor(model, scaler, backend=backend), short)
            res[f"plain_{backend}"] = _stream_stats(plain, warm)
            ok = np.isfinite(plain["forecast"][0])
            diff = np.abs(plain["forecast"][:, ok] - fast["forecast"][:, : short.shape[1]][:, ok])
            res[f"plain_{backend}"]["max_abs_diff"] = float(diff.max()) if diff.size else 0.0
        for backend in ("numpy", "torch"):
            p = res[f"plain_{backend}"]
            res[f"compute_ratio_vs_{backend}"] = _ratio(p["compute_mean_ms"], res["partitioned"]["compute_mean_ms"])
            res[f"latency_p99_ratio_vs_{backend}"] = _ratio(p["latency_p99_ms"], res["partitioned"]["latency_p99_ms"])
        # the contract key the tune stage reads with control.use_measured_latency
        res["latency_p99_ms"] = res["partitioned"]["latency_p99_ms"]
        res["compute_mean_ms"] = res["partitioned"]["compute_mean_ms"]
        return res
    finally:
        torch.set_num_threads(torch_threads)


def bench_controller(cfg: dict, ts: float, n: int, repeats: int) -> dict:
    try:
        from .control.closed_loop import servo_loop
        from .control.mirror import mirror_tf
        from .control.pid import PIDGains
    except ImportError as exc:  # pragma: no cover - written by another developer
        return {"skipped": f"control.closed_loop not available ({exc})"}
    mir, pid = cfg["control"]["mirror"], cfg["control"]["pid"]
    loop = servo_loop(
        mirror_tf(float(mir["f_hz"]), float(mir["zeta"]), ts),
        PIDGains(kp=float(pid["kp"]), ki=float(pid["ki"]), kd=float(pid["kd"])),
    )
    ref = _series(n, seed=4)
    tf_t, loop_t = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        m_tf, _ = loop.simulate(ref)
        tf_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        m_loop, _ = loop.simulate_loop(ref)
        loop_t.append(time.perf_counter() - t0)
    res = {
        "n_samples": int(n),
        "transfer_function_s": _median(tf_t),
        "per_sample_loop_s": _median(loop_t),
        "max_abs_diff": float(np.max(np.abs(np.asarray(m_tf) - np.asarray(m_loop)))),
    }
    res["speedup"] = _ratio(res["per_sample_loop_s"], res["transfer_function_s"])
    return res


def bench_adaptation(cfg: dict, n: int, seed: int = TWIN_SEED) -> dict:
    """CPU time per sample of the adaptive controllers and the supervisor against Ts.

    One synthetic minute (twin segment 1, ``n`` samples), the config's mirror, PID gains
    (``control.pid``) and adaptation/supervisor settings; the static feedforward is fitted on
    twin segment 0. Process CPU time of each controller's own work
    (:func:`predictive_pointing.control.adaptive.cost_per_sample`), one BLAS thread expected.
    """
    from .control.adaptive import AdaptiveFeedforward, cost_per_sample
    from .control.controllers import Feedforward, Loop, TraditionalPID
    from .control.feedforward import fit_feedforward
    from .control.mirror import mirror_tf
    from .control.pid import PIDGains
    from .control.supervisor import Supervisor
    from .control.timing import TimingModel
    from .data.synthetic import SyntheticParams, generate_segment

    cfg = load_config(cfg)
    ctl, sup = cfg["control"], cfg["supervisor"]
    ts_ms = SyntheticParams().ts_ms  # the twin's sample period: n samples exactly
    params = SyntheticParams(seed=seed, n_segments=2, duration_s=n * ts_ms * 1e-3, ts_ms=ts_ms, novel_line_segments=[])
    train, test = generate_segment(params, 0), generate_segment(params, 1)
    ts = train.ts
    timing = TimingModel(ts=ts, delay_ms=ctl["delay_ms"], model_latency_ms=ctl["model_latency_ms"],
                         horizon=cfg["model"]["horizon"], lead=ctl["lead"]).check()
    mirror = mirror_tf(ctl["mirror"]["f_hz"], ctl["mirror"]["zeta"], ts)
    loop = Loop(ts=ts, timing=timing, mirror=mirror, gains=PIDGains(ctl["pid"]["kp"], ctl["pid"]["ki"], ctl["pid"]["kd"]))
    fir = fit_feedforward(train.xy, mirror, timing.latency_samples, ctl["feedforward"]["taps"], ctl["feedforward"]["ridge"])
    adaptive = AdaptiveFeedforward.from_config(fir, cfg)
    supervisor = Supervisor("feedforward_adaptive", float(sup["window_ms"]), float(sup["ratio"]), float(sup["dwell_ms"]),
                            float(sup["blend_ms"]), float(sup["fallback_hold_ms"]))
    per = cost_per_sample(test.xy, loop, [TraditionalPID(), Feedforward(fir), adaptive, supervisor], repeats=2)
    return {"n_samples": int(test.xy.shape[1]), "ts_s": ts,
            "per_sample_s": per, "fraction_of_ts": {k: v / ts for k, v in per.items()}}


def bench_lqg(cfg: dict, n: int, steps: int, seed: int = TWIN_SEED) -> dict:
    """Streaming cost of ``lqg`` (one axis, its state-space update per sample) next to the feedforward's FIR.

    Both fitted on twin segment 0 (``n`` samples) with the config's mirror, timing and ``lqg``
    section, streamed over ``steps`` samples of segment 1: wall time of each update
    (``perf_counter_ns``), p50 / p99 against Ts; and the CPU of the whole-segment LTI
    simulation (``sosfilt``) of both axes.
    """
    from .control.feedforward import _shift_hold, fit_feedforward
    from .control.lqg import LQGSettings, design
    from .control.mirror import mirror_tf
    from .control.timing import TimingModel
    from .data.synthetic import SyntheticParams, generate_segment

    cfg = load_config(cfg)
    ctl = cfg["control"]
    ts_ms = SyntheticParams().ts_ms
    params = SyntheticParams(seed=seed, n_segments=2, duration_s=n * ts_ms * 1e-3, ts_ms=ts_ms, novel_line_segments=[])
    train, test = generate_segment(params, 0), generate_segment(params, 1)
    ts = train.ts
    L = TimingModel(ts=ts, delay_ms=ctl["delay_ms"], model_latency_ms=ctl["model_latency_ms"],
                    horizon=cfg["model"]["horizon"], lead=ctl["lead"]).latency_samples
    mirror = mirror_tf(ctl["mirror"]["f_hz"], ctl["mirror"]["zeta"], ts)
    t0 = time.process_time()
    d = design(train.xy, ts, L, mirror, LQGSettings.from_config(cfg))
    t_design = time.process_time() - t0
    fir = fit_feedforward(train.xy, mirror, L, ctl["feedforward"]["taps"], ctl["feedforward"]["ridge"])
    z = _shift_hold(test.xy, L)[0, :steps]
    step = d.streaming(0)
    t_lqg = np.empty(z.size)
    for k, v in enumerate(z):
        t1 = time.perf_counter_ns()
        step(v)
        t_lqg[k] = time.perf_counter_ns() - t1
    h, buf = fir.h[0], np.zeros(fir.taps)
    t_ff = np.empty(z.size)
    for k, v in enumerate(z):
        t1 = time.perf_counter_ns()
        buf[1:] = buf[:-1]
        buf[0] = v
        float(h @ buf)
        t_ff[k] = time.perf_counter_ns() - t1
    t0 = time.process_time()
    d.command(test.xy)
    t_sim = time.process_time() - t0

    def stats(t):
        return {"p50_us": float(np.percentile(t, 50) / 1e3), "p99_us": float(np.percentile(t, 99) / 1e3),
                "p99_fraction_of_ts": float(np.percentile(t, 99) * 1e-9 / ts)}

    return {"n_samples": int(test.xy.shape[1]), "steps": int(z.size), "ts_s": ts,
            "lqg_states": int(d.axes[0].Ac.shape[0]), "lqg_modes": [len(a.model.modes) for a in d.axes],
            "feedforward_taps": int(fir.taps), "lqg": stats(t_lqg), "feedforward": stats(t_ff),
            "design_cpu_s": t_design, "segment_cpu_s": t_sim}


def bench_round_trip(bundles_dir: str | os.PathLike, ts: float, n: int, pace: str = "ts") -> dict:
    """Round trip and service compute per exported bundle (``<bundles_dir>/<controller>/manifest.json``)."""
    from .deploy.replay import round_trip

    out = {}
    xy = _series(n)
    for folder in sorted(p.parent for p in Path(bundles_dir).glob("*/manifest.json")):
        rep = round_trip(folder, xy, ts, pace=pace)
        svc = rep["service"]
        out[folder.name] = {"frames": rep["frames_sent"], "pace": pace, "rtt_p50_ms": rep["rtt_p50_s"] * 1e3,
                            "rtt_p99_ms": rep["rtt_p99_s"] * 1e3, "rtt_p999_ms": rep["rtt_p999_s"] * 1e3,
                            "rtt_over_ts": rep["rtt_over_ts"], "compute_p50_ms": svc["compute_p50_s"] * 1e3,
                            "compute_p99_ms": svc["compute_p99_s"] * 1e3, "compute_p999_ms": svc["compute_p999_s"] * 1e3,
                            "compute_over_ts": svc["compute_over_ts"], "lost": rep["replies_out_of_order"]}
    return {"ts_ms": ts * 1e3, "n_samples": int(n), "controllers": out}


def workflow_dir(path: str | os.PathLike | None = None) -> Path:
    """The workflow's folder (the one with the ``Snakefile``): ``path``, by default the current directory."""
    folder = Path.cwd() if path is None else Path(path)
    if not (folder / "Snakefile").is_file():
        raise ConfigError(f"{folder}: no Snakefile here; run the workflow benchmark from the repository root "
                          "or name the workflow's folder")
    return folder.resolve()


def workflow_run(configfile: str | os.PathLike, cores: int = 2, results_name: str = "bench_workflow",
                 timeout_s: float | None = None, workdir: str | os.PathLike | None = None) -> dict:
    """Run the whole workflow (``snakemake --cores N``) from empty results in a subprocess.

    ``workdir``: the workflow's folder (with the ``Snakefile``; default: the current
    directory, see :func:`workflow_dir`); snakemake runs there. The config is copied with
    ``data.name = results_name`` so that the run starts from an empty
    ``<workdir>/results/<results_name>``; returns wall time, return code and the peak RSS
    of the children (``ru_maxrss`` of ``RUSAGE_CHILDREN``: the largest waited-for descendant).
    """
    import shutil
    import tempfile

    import yaml

    root = workflow_dir(workdir)
    cfg = yaml.safe_load(Path(configfile).read_text()) or {}
    cfg.setdefault("data", {})["name"] = results_name  # an override of the user's file, not a default
    results = root / "results" / results_name
    if results.exists():
        shutil.rmtree(results)
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as fh:
        yaml.safe_dump(cfg, fh)
        tmp = fh.name
    snakemake = shutil.which("snakemake") or str(Path(sys.executable).with_name("snakemake"))
    cmd = [snakemake, "--cores", str(int(cores)), "--configfile", tmp]
    try:
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=timeout_s)
        wall = time.perf_counter() - t0
    finally:
        os.unlink(tmp)
    rss_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {
        "configfile": str(configfile),
        "workdir": str(root),
        "cores": int(cores),
        "results": str(results),
        "returncode": proc.returncode,
        "wall_s": wall,
        "peak_rss_children_mb": rss_kb / 1024.0,
        "stderr_tail": proc.stderr[-2000:],
    }


# ----------------------------------------------------------------------------- report
def _fmt(x, unit="") -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        s = f"{x:.4g}"
    else:
        s = str(x)
    return s + unit


def to_markdown(res: dict) -> str:
    m = res["machine"]
    lines = [
        "# Benchmark: plain vs fast",
        "",
        f"Machine: {m['cpu']}, {m['usable_cores']} usable cores, torch {m['torch']}, numpy {m['numpy']}, "
        f"scipy {m['scipy']}; torch threads {m['torch_threads_batch']} (batch, training), 1 (streaming). "
        f"Load average at start {m['load_average_start'][0]:.2f}, at end {m['load_average_end'][0]:.2f}. "
        f"Medians over {res['repeats']} repeats{' (quick mode: small sizes)' if res['quick'] else ''}.",
        "",
        "| section | quantity | plain | fast | ratio |",
        "|---|---|---|---|---|",
    ]
    b = res.get("batch_inference")
    if b and "skipped" in b:
        lines.append(f"| batch inference | skipped: {b['skipped']} | | | |")
    elif b:
        lines.append(
            f"| batch inference | {b['n_windows']} windows ({b['n_samples']} samples), s | "
            f"{_fmt(b['plain_s'])} | {_fmt(b['fast_s'])} | {_fmt(b['speedup'], 'x')} |"
        )
    t = res.get("training")
    if t and "skipped" in t:
        lines.append(f"| training | skipped: {t['skipped']} | | | |")
    elif t:
        p, f = t["plain"], t["fast"]
        lines += [
            f"| training | windows / s | {_fmt(p['windows_per_s'])} | {_fmt(f['windows_per_s'])} | {_fmt(t['speedup'], 'x')} |",
            f"| training | s per paper epoch ({PAPER_EPOCH_WINDOWS} windows, extrapolated) | "
            f"{_fmt(p['paper_epoch_s'])} | {_fmt(f['paper_epoch_s'])} | |",
            f"| training | s for {PAPER_EPOCHS} epochs (extrapolated) | {_fmt(p['paper_50_epochs_s'])} | "
            f"{_fmt(f['paper_50_epochs_s'])} | |",
        ]
    tt = res.get("time_to_quality")
    if tt:
        p, f = tt["plain"], tt["fast"]
        what = (f"time to quality ({tt['seconds']:.0f} s of data, {tt['epochs']} epochs, init {tt['init']}, "
                f"lr {tt['lr']:g}, {tt['threads']} threads)")

        def _s(x):
            return _fmt(x["seconds"], " s") + (f" (epoch {x['epoch']})" if x["epoch"] is not None else " (never)")

        lines += [
            f"| {what} | s to the linear predictor's validation MSE ({_fmt(tt['targets']['linear'])}) | "
            f"{_s(p['time_to']['linear'])} | {_s(f['time_to']['linear'])} | "
            f"{_fmt(_ratio_t(p, f, 'linear'), 'x')} |",
            f"| {what} | s to the plain trainer's best validation MSE ({_fmt(tt['targets']['plain_best'])}) | "
            f"{_s(p['time_to']['plain_best'])} | {_s(f['time_to']['plain_best'])} | "
            f"{_fmt(_ratio_t(p, f, 'plain_best'), 'x')} |",
            f"| {what} | validation MSE at epoch 0 / best (epoch) | {_fmt(p['init_val_mse'])} / "
            f"{_fmt(p['best_val_mse'])} ({p['best_epoch']}) | {_fmt(f['init_val_mse'])} / {_fmt(f['best_val_mse'])} "
            f"({f['best_epoch']}) | |",
            f"| {what} | wall time of all epochs, s | {_fmt(p['total_s'])} | {_fmt(f['total_s'])} | "
            f"{_fmt(_ratio(p['total_s'], f['total_s']), 'x')} |",
        ]
    tq = res.get("training_quality")
    if tq:
        p, f = tq["plain"], tq["fast"]
        what = f"{tq['epochs']} epochs on {tq['seconds']:.0f} s of data"
        lines += [
            f"| training quality ({what}) | best validation MSE (scaled) | {_fmt(p['best_val_mse'])} | "
            f"{_fmt(f['best_val_mse'])} | {_fmt(tq['val_mse_ratio_fast_over_plain'], 'x')} (fast / plain) |",
            f"| training quality ({what}) | wall time, s | {_fmt(p['total_s'])} | {_fmt(f['total_s'])} | "
            f"{_fmt(tq['speedup'], 'x')} |",
        ]
    s = res.get("streaming")
    q = s["partitioned"] if s else None
    for backend in ("numpy", "torch") if s else ():
        pl = s[f"plain_{backend}"]
        lines += [
            f"| streaming ({backend} matvec vs partitioned) | latency p50, ms | {_fmt(pl['latency_p50_ms'])} | "
            f"{_fmt(q['latency_p50_ms'])} | {_fmt(_ratio(pl['latency_p50_ms'], q['latency_p50_ms']), 'x')} |",
            f"| streaming ({backend} matvec vs partitioned) | latency p99, ms | {_fmt(pl['latency_p99_ms'])} | "
            f"{_fmt(q['latency_p99_ms'])} | {_fmt(s[f'latency_p99_ratio_vs_{backend}'], 'x')} |",
            f"| streaming ({backend} matvec vs partitioned) | mean compute / sample, ms | "
            f"{_fmt(pl['compute_mean_ms'])} | {_fmt(q['compute_mean_ms'])} | {_fmt(s[f'compute_ratio_vs_{backend}'], 'x')} |",
        ]
    c = res.get("controller")
    if c and "skipped" in c:
        lines.append(f"| controller | skipped: {c['skipped']} | | | |")
    elif c:
        lines.append(
            f"| controller ({c['n_samples']} samples) | s (per-sample loop vs transfer function) | "
            f"{_fmt(c['per_sample_loop_s'])} | {_fmt(c['transfer_function_s'])} | {_fmt(c['speedup'], 'x')} |"
        )
    ad = res.get("adaptation")
    if ad:
        for name in ("feedforward_adaptive", "supervised"):
            lines.append(
                f"| adaptation ({ad['n_samples']} samples, one thread) | {name}: CPU per sample, us (static "
                f"feedforward vs {name}) | {_fmt(ad['per_sample_s']['feedforward'] * 1e6)} | "
                f"{_fmt(ad['per_sample_s'][name] * 1e6)} | {100 * ad['fraction_of_ts'][name]:.2f} % of Ts |")
    lq = res.get("lqg")
    if lq:
        lines.append(
            f"| lqg streaming ({lq['steps']} samples, one axis, {lq['lqg_states']} states) | per-sample update "
            f"p50 / p99, us (feedforward FIR, {lq['feedforward_taps']} taps vs lqg) | {_fmt(lq['feedforward']['p50_us'])} / "
            f"{_fmt(lq['feedforward']['p99_us'])} | {_fmt(lq['lqg']['p50_us'])} / {_fmt(lq['lqg']['p99_us'])} | "
            f"{100 * lq['lqg']['p99_fraction_of_ts']:.1f} % of Ts (p99) |")
    sm = res.get("simulation")
    if sm:
        lines.append(
            f"| simulation + evaluation ({sm['n_segments']} test segments of {sm['results_dir']}, one process) | s | "
            f"| {_fmt(sm['total_s'])} (simulate {_fmt(sm['simulate_s'])}, evaluate {_fmt(sm['evaluate_s'])}) | |"
        )
    rt = res.get("round_trip")
    for name, r in (rt["controllers"].items() if rt else ()):
        lines.append(
            f"| round trip over loopback ZeroMQ ({r['frames']} frames, one per Ts = {_fmt(rt['ts_ms'])} ms) | "
            f"{name}: p50 / p99 / p99.9, ms (service compute p99) | {_fmt(r['rtt_p50_ms'])} / {_fmt(r['rtt_p99_ms'])} / "
            f"{_fmt(r['rtt_p999_ms'])} | {_fmt(r['compute_p99_ms'])} | {r['rtt_over_ts']} round trips over Ts |")
    w = res.get("workflow")
    if w:
        lines.append(
            f"| workflow | snakemake --cores {w['cores']} from empty results (rc {w['returncode']}) | "
            f"{_fmt(w['wall_s'], ' s')} | peak RSS {_fmt(w['peak_rss_children_mb'], ' MB')} | |"
        )
    lines.append("")
    if q:
        lines += [
            f"Streaming: {q['steps']} steps for the partitioned predictor ({s['direct_taps']} direct taps; "
            f"p99.9 latency {_fmt(q['latency_p999_ms'])} ms, max {_fmt(q['latency_max_ms'])} ms; compute p99 "
            f"{_fmt(q['compute_p99_ms'])} ms, max {_fmt(q['compute_max_ms'])} ms), "
            f"{s['plain_numpy']['steps']} steps for each plain matvec; one thread. "
            "Latency = time in push (sample in, forecast out); compute = push + background."
            + (f" Compute over the deadline Ts = {_fmt(q['deadline_ms'])} ms on "
               f"{_fmt(100 * q['over_deadline_fraction'])} % of samples (p99.9 {_fmt(q['compute_p999_ms'])} ms)."
               if "deadline_ms" in q else ""),
            "",
        ]
        nf = s.get("neural_feedforward")
        if nf:
            lines += [
                f"Neural feedforward (the same network with output offset L = {nf['lag']}, "
                f"`NeuralFeedforwardModel.streaming()`), {nf['steps']} steps: latency p99 "
                f"{_fmt(nf['latency_p99_ms'])} ms, p99.9 {_fmt(nf['latency_p999_ms'])} ms; compute mean "
                f"{_fmt(nf['compute_mean_ms'])} ms, p99 {_fmt(nf['compute_p99_ms'])} ms, over Ts on "
                f"{_fmt(100 * nf['over_deadline_fraction'])} % of samples.",
                "",
            ]
    return "\n".join(lines)


#: the benchmark's sections (run by default, in this order); ``simulation``, ``round_trip``,
#: ``training_quality`` and ``workflow`` are extra, asked for by their own argument
SECTIONS = ("batch", "training", "streaming", "controller", "adaptation", "lqg")


def run_bench(cfg: dict, out_dir: str | os.PathLike, *, quick: bool = False, repeats: int = 5,
              workflow: str | os.PathLike | None = None, threads: int | None = 1,
              trainer_quality_s: float | None = None, sections: tuple[str, ...] | None = None,
              simulation_of: str | os.PathLike | None = None,
              workflow_dir: str | os.PathLike | None = None,
              bundles_of: str | os.PathLike | None = None) -> dict:
    """Run every section; write ``bench.json`` and ``bench.md`` into ``out_dir``; return the results.

    ``cfg``: anything :func:`config.load_config` takes (validated and completed here).
    ``workflow``: a config file to time the whole workflow with, run in ``workflow_dir``
    (the folder with the ``Snakefile``; default: the current directory).

    ``threads``: torch threads for batch inference and training (both ways alike). The
    default 1 gives reproducible ratios on a shared machine (multi-threaded small FFTs and
    matmuls suffer most from other processes' load); ``None`` takes ``model.threads``.
    Streaming always runs on one thread. ``trainer_quality_s`` adds the plain-vs-fast
    training comparison on that many seconds of data (slow: minutes to an hour).
    ``sections`` restricts the run to some of batch, training, streaming, controller, adaptation, lqg.
    """
    import torch

    from .model.patch_mlp import PatchMLP

    cfg = load_config(cfg)
    repeats = max(1, int(repeats))
    if threads is None:
        threads = int(cfg["model"]["threads"])
    threads = max(1, int(threads))
    torch.set_num_threads(threads)
    ts = _ts(cfg)
    mcfg = _model_config(cfg, quick)
    torch.manual_seed(0)
    model = PatchMLP(mcfg).eval()
    n_minute = int(round(60.0 / ts))
    if quick:
        n_batch, n_train, steps, plain_steps, n_ctl = 3000, 2000, 2000, 500, 3000
    else:
        n_batch, n_train, steps, plain_steps, n_ctl = n_minute, 20000, 100_000, 20_000, n_minute
    res: dict = {
        "quick": bool(quick),
        "repeats": repeats,
        "ts_s": ts,
        "model": {**mcfg.to_dict(), "n_parameters": model.n_parameters(), "weights": "random (seed 0)"},
        "machine": machine_facts(threads),
    }
    unknown = sorted(set(sections or ()) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"bench sections: unknown {', '.join(unknown)} (expected some of {', '.join(SECTIONS)})")
    want = set(sections or SECTIONS)
    if "batch" in want:
        log.info("bench: batch inference on %d samples", n_batch)
        res["batch_inference"] = bench_batch(model, n_batch, repeats)
    if "training" in want:
        log.info("bench: training throughput on %d samples", n_train)
        res["training"] = bench_training(mcfg, ts, n_train, min(repeats, 3), threads)
        train_threads = int(cfg["model"]["threads"])
        ttq_cfg = mcfg if not quick else type(mcfg).from_dict({**mcfg.to_dict(), "epochs": 2})
        log.info("bench: time to quality of both trainers, %d epochs, %d threads", ttq_cfg.epochs, train_threads)
        res["time_to_quality"] = bench_time_to_quality(cfg, ttq_cfg, train_threads, 2.0 if quick else 60.0)
    torch.set_num_threads(threads)
    if "streaming" in want:
        log.info("bench: streaming, %d steps", steps)
        from .control.timing import TimingModel

        lag = TimingModel(ts=ts, delay_ms=cfg["control"]["delay_ms"], model_latency_ms=cfg["control"]["model_latency_ms"],
                          horizon=mcfg.horizon).latency_samples
        res["streaming"] = bench_streaming(model, steps, plain_steps, ts=ts, feedforward_lag=lag)
    if "controller" in want:
        log.info("bench: controller simulation on %d samples", n_ctl)
        res["controller"] = bench_controller(cfg, ts, n_ctl, repeats)
    if "adaptation" in want:
        log.info("bench: adaptive controllers and supervisor on %d samples", n_ctl)
        res["adaptation"] = bench_adaptation(cfg, n_ctl)
    if "lqg" in want:
        log.info("bench: lqg streaming on %d samples", min(steps, 20000))
        res["lqg"] = bench_lqg(cfg, n_ctl, min(steps, 20000))
    if simulation_of:
        log.info("bench: simulation + evaluation of every test segment of %s", simulation_of)
        res["simulation"] = bench_simulation(simulation_of, cfg)
    if bundles_of:
        log.info("bench: round trip of every bundle in %s", bundles_of)
        res["round_trip"] = bench_round_trip(bundles_of, ts, 2000 if quick else 20000)
    if trainer_quality_s:
        log.info("bench: plain vs fast trainer on %.0f s of data", trainer_quality_s)
        res["training_quality"] = bench_training_quality(
            mcfg, 2.0 if quick else trainer_quality_s, 2 if quick else mcfg.epochs, threads)
    if workflow is not None:
        log.info("bench: whole workflow with %s", workflow)
        res["workflow"] = workflow_run(workflow, cores=2, workdir=workflow_dir)
    res["machine"]["load_average_end"] = list(os.getloadavg())
    out_dir = Path(out_dir)
    io.write_json(out_dir / "bench.json", res)
    io.write_text(out_dir / "bench.md", to_markdown(res))
    return res

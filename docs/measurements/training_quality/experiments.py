"""Training-quality experiments of the Patch-MLP (issue 10): why random-init training stays
above the linear predictor, and what the linear warm start does.

Run from the repository root with the venv active, one or more experiments by name:

    python docs/measurements/training_quality/experiments.py conditioning random centred ...

Each experiment appends one JSON line to ``results.jsonl`` beside this file (its name, the
data, the config, per-epoch train/val MSE and elapsed seconds, the linear predictor's
validation MSE on the same split, and ``uptime`` before and after: the machine is shared).

Data: ``default`` is the synthetic twin's training segment (seed 4034, segment 0, the
full minute); ``variant`` is a twin of our own (``variant_series``): other mode
frequencies, an 83 Hz line that starts mid-minute, pixel units with a DC offset of 1000 px.
All runs: the paper's architecture (2,739,330 parameters), fast trainer, chunk 1024,
2 threads, seed 0, unless the experiment says otherwise.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from predictive_pointing.data.synthetic import SyntheticParams, ar2_stationary, generate_segment, resonator
from predictive_pointing.forecast.linear import LinearForecaster
from predictive_pointing.model import train as tr
from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP, PatchMLPConfig

HERE = Path(__file__).resolve().parent
OUT = HERE / "results.jsonl"
TS = 2.44e-4
THREADS = int(__import__("os").environ.get("TQ_THREADS", "2"))  # 1 on a crowded machine (no spin-waiting)


def default_series() -> np.ndarray:
    return generate_segment(SyntheticParams(seed=4034), 0).xy


def variant_series(seed: int = 11, n: int = 245_902) -> np.ndarray:
    """Our own twin: resonators at 17/33.5/71/118 Hz (x and y mixed), a 83 Hz line from
    t = 30 s on, slow drift, sensor noise; pixels around a DC offset of (1000, 750) px."""
    rng = np.random.default_rng(seed)
    out = np.zeros((2, n))
    for f, zeta, ax, ay in ((17.0, 0.02, 3.0, 1.0), (33.5, 0.015, 1.5, -2.5), (71.0, 0.01, 0.8, 0.6),
                            (118.0, 0.01, 0.4, 0.5)):
        y = ar2_stationary(resonator(f, zeta, TS), rng.standard_normal((1, n)), rng)[0]
        out += np.array([[ax], [ay]]) * y
    k = np.arange(n)
    line = np.where(k * TS >= 30.0, 1.0, 0.0) * np.sin(2 * np.pi * 83.0 * k * TS + 0.4)
    out += np.array([[1.2], [0.5]]) * line
    drift = ar2_stationary(np.array([1.0, -1.999, 0.999001]), rng.standard_normal((2, n)), rng)
    out += 2.0 * drift + 0.1 * rng.standard_normal((2, n))
    return out + np.array([[1000.0], [750.0]])


DATA = {"default": default_series, "variant": variant_series}


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def linear_val(xy: np.ndarray, cfg: PatchMLPConfig) -> dict:
    lin = LinearForecaster(cfg.horizon, orders=(8, 16, 32, 64, 128, 256), ridge=1e-6, window=cfg.window,
                           val_fraction=cfg.val_fraction).fit(xy)
    return {"order": lin.order, "val_mse": float(lin.val_mse.min())}


def record(name: str, data: str, cfg: PatchMLPConfig, hist: dict, extra: dict, up0: str) -> None:
    row = {"experiment": name, "data": data, "config": cfg.to_dict(), "threads": THREADS,
           "uptime_before": up0, "uptime_after": uptime(),
           **extra,
           "init_val_loss": hist.get("init_val_loss"), "init_elapsed_s": hist.get("init_elapsed_s"),
           "train_loss": hist["train_loss"], "val_loss": hist["val_loss"], "elapsed_s": hist["elapsed_s"],
           "best_val_loss": hist["best_val_loss"], "best_epoch": hist["best_epoch"],
           "total_seconds": hist["total_seconds"], "linear_warm_start": hist.get("linear_warm_start")}
    with OUT.open("a") as fh:
        fh.write(json.dumps(row) + "\n")
    print(f"{name} [{data}]: best val {hist['best_val_loss']:.4e} at epoch {hist['best_epoch']}, "
          f"linear {extra.get('linear', {}).get('val_mse', float('nan')):.4e}, {hist['total_seconds']:.0f} s", flush=True)


def run_trainer(name: str, data: str, **over) -> None:
    """The package's trainer (``train_patchmlp``) with config overrides."""
    up0 = uptime()
    xy = DATA[data]()
    cfg = PatchMLPConfig(**{"chunk": 1024, "trainer": "fast", "lr_schedule": "cosine", **over})
    h = tr.train_patchmlp(xy, TS, cfg, threads=THREADS, progress=False).history
    record(name, data, cfg, h, {"linear": linear_val(xy, cfg)}, up0)


def run_centred(name: str, data: str, epochs: int, lr: float, schedule_epochs: int | None = None) -> None:
    """Random init, fast trainer, but inputs and targets shifted by the training mean
    (scaled units): the same loss up to that shift, a better-conditioned first layer.
    An experiment only (the package's trainer does not change inputs). ``schedule_epochs``:
    the cosine runs over that many epochs (50: the first ``epochs`` of the paper's run, to
    compare with ``../train_cosine_chunk1024_history.json``, the same run uncentred)."""
    up0 = uptime()
    xy = DATA[data]()
    cfg = PatchMLPConfig(chunk=1024, trainer="fast", lr_schedule="cosine", epochs=epochs, lr=lr)
    torch.set_num_threads(THREADS)
    t_start = time.perf_counter()
    ws = tr.window_split(xy.shape[1], cfg)
    z = MinMaxScaler.fit(xy).transform(xy)
    mean = z[:, : ws.split].mean(axis=1, keepdims=True)
    series = torch.from_numpy((z - mean).astype(np.float32))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    model = PatchMLP(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    steps = len(tr._fast_chunks(np.random.default_rng(0), ws.n_train, cfg.chunk))
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=(schedule_epochs or epochs) * (steps + 1))
    h = {"train_loss": [], "val_loss": [], "elapsed_s": [],
         "init_val_loss": tr.evaluate_fast(model, series, ws.split, ws.n_val)}
    for _ in range(epochs):
        model.train()
        tot = cnt = 0
        for j0, j1 in tr._fast_chunks(rng, ws.n_train, cfg.chunk):
            piece, y = tr.fast_chunk(series, j0, j1, cfg)
            opt.zero_grad(set_to_none=True)
            loss = F.mse_loss(tr.fast_outputs(model, piece), y)
            loss.backward()
            opt.step()
            sched.step()
            tot += loss.item() * (j1 - j0)
            cnt += j1 - j0
        h["train_loss"].append(tot / cnt)
        h["val_loss"].append(tr.evaluate_fast(model, series, ws.split, ws.n_val))
        h["elapsed_s"].append(time.perf_counter() - t_start)
        print(f"  epoch {len(h['val_loss'])}: train {h['train_loss'][-1]:.3e} val {h['val_loss'][-1]:.3e}", flush=True)
    h["best_val_loss"] = min(h["val_loss"])
    h["best_epoch"] = int(np.argmin(h["val_loss"])) + 1
    h["total_seconds"] = time.perf_counter() - t_start
    record(name, data, cfg, h, {"linear": linear_val(xy, cfg), "shift": mean.ravel().tolist()}, up0)


def conditioning(data: str = "default", n_lags: int = 2000) -> None:
    """Eigenvalues of the windows' second-moment matrix E[x x^T] (what a random-init first
    layer sees) and of their covariance (the same windows, mean removed), 2 x n_lags inputs."""
    up0 = uptime()
    xy = DATA[data]()
    cfg = PatchMLPConfig()
    ws = tr.window_split(xy.shape[1], cfg)
    z = MinMaxScaler.fit(xy).transform(xy)[:, : ws.split]
    mean = z.mean(axis=1)
    out = {"experiment": "conditioning", "data": data, "n_inputs": 2 * n_lags, "scaled_mean": mean.tolist(),
           "uptime_before": up0}
    for label, zz, centred in (("second_moment", z, False), ("covariance", z - mean[:, None], True)):
        # block-Toeplitz (stationary) estimate from the lag products
        n = zz.shape[1]
        lag = np.zeros((2, 2, n_lags))
        nfft = 1 << (2 * n).bit_length()
        f = np.fft.rfft(zz, nfft)
        for a in range(2):
            for b in range(2):
                lag[a, b] = np.fft.irfft(f[a] * np.conj(f[b]), nfft)[:n_lags] / n
        i = np.arange(n_lags)
        d = i[:, None] - i[None, :]
        m = np.zeros((2 * n_lags, 2 * n_lags))
        for a in range(2):
            for b in range(2):
                blk = np.where(d >= 0, lag[a, b][np.abs(d)], lag[b, a][np.abs(d)])
                m[a * n_lags:(a + 1) * n_lags, b * n_lags:(b + 1) * n_lags] = blk
        ev = np.linalg.eigvalsh(0.5 * (m + m.T))
        ev = np.clip(ev, 1e-300, None)
        out[label] = {"max": float(ev[-1]), "second": float(ev[-2]), "min": float(ev[0]),
                      "median": float(np.median(ev)), "cond": float(ev[-1] / ev[0]),
                      "top_over_second": float(ev[-1] / ev[-2]),
                      "fraction_of_trace_top": float(ev[-1] / ev.sum())}
    out["uptime_after"] = uptime()
    with OUT.open("a") as fh:
        fh.write(json.dumps(out) + "\n")
    print(json.dumps(out, indent=1))


EXPERIMENTS = {
    "conditioning": lambda: conditioning("default"),
    "conditioning_variant": lambda: conditioning("variant"),
    "random": lambda: run_trainer("random_lr1e-3_4ep", "default", epochs=4, init="random", lr=1e-3),
    "centred": lambda: run_centred("centred_random_lr1e-3_4ep", "default", epochs=4, lr=1e-3),
    "centred50": lambda: run_centred("centred_random_lr1e-3_4of50ep", "default", epochs=4, lr=1e-3,
                                     schedule_epochs=50),
    "centred50_2ep": lambda: run_centred("centred_random_lr1e-3_2of50ep", "default", epochs=2, lr=1e-3,
                                         schedule_epochs=50),
    "random_lr3e-4": lambda: run_trainer("random_lr3e-4_4ep", "default", epochs=4, init="random", lr=3e-4),
    **{f"warm_lr{lr:g}": (lambda lr=lr: run_trainer(f"warm_lr{lr:g}_4ep", "default", epochs=4, init="linear",
                                                    finetune_lr=lr))
       for lr in (1e-6, 3e-6, 1e-5, 3e-5, 1e-4)},
    **{f"warm512_{data}_lr{lr:g}_{ep}ep": (lambda data=data, lr=lr, ep=ep: run_trainer(
        f"warm512_lr{lr:g}_{ep}ep", data, epochs=ep, init="linear", finetune_lr=lr,
        init_orders=(8, 16, 32, 64, 128, 256, 512)))
       for data in ("default", "variant") for lr in (3e-6, 1e-5) for ep in (4, 6, 8)},
    "warm_long": lambda: run_trainer("warm_lr1e-5_12ep", "default", epochs=12, init="linear", finetune_lr=1e-5),
    "warm_variant": lambda: run_trainer("warm_lr1e-5_4ep", "variant", epochs=4, init="linear", finetune_lr=1e-5),
    "random_variant": lambda: run_trainer("random_lr1e-3_4ep", "variant", epochs=4, init="random", lr=1e-3),
}

if __name__ == "__main__":
    import logging

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    names = sys.argv[1:] or list(EXPERIMENTS)
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        sys.exit(f"unknown experiment(s) {unknown}; known: {', '.join(EXPERIMENTS)}")
    for name in names:
        EXPERIMENTS[name]()

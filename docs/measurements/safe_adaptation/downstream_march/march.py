"""One controller's downstream loop on one minute, as the simulate stage closes it (downstream.sense_one).

    OMP_NUM_THREADS=1 python docs/measurements/safe_adaptation/downstream_march/march.py SEGMENT CONTROLLER [--no-memo]

Reads results/ds_march (config.yaml here: downstream, no readback, the true mirror 5 % slower). Prints how the
relaxation ended (whole series, or marched: windows, runs, runs of the whole series) and the CPU seconds.
--no-memo: the refit vets without their memo (adaptive.memoised_vet builds a fresh vet every run), for the
cost comparison. One BLAS thread, as Snakemake gives a one-thread job.
"""
import logging
import sys
import time
from pathlib import Path

root = Path(__file__).resolve().parents[4]
R = root / "results" / "ds_march"

from predictive_pointing.config import load_config  # noqa: E402
from predictive_pointing.control import adaptive  # noqa: E402
from predictive_pointing.control import downstream as ds  # noqa: E402
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop, read_pid_info  # noqa: E402
from predictive_pointing.data.segments import read_index, read_segment  # noqa: E402
from predictive_pointing.forecast.registry import load_forecaster  # noqa: E402


def config() -> dict:
    import yaml

    cfg = yaml.safe_load((root / "config" / "config.yaml").read_text())
    for key, val in yaml.safe_load((Path(__file__).parent / "config.yaml").read_text()).items():
        cfg[key] = {**cfg.get(key, {}), **val} if isinstance(val, dict) else val
    cfg["control"]["mirror_error"] = {"f_pct": -5.0, "zeta_pct": 0.0}
    return load_config(cfg)


def main(segment: str, name: str, memo: bool = True) -> None:
    cfg = config()
    if not memo:
        adaptive.memoised_vet = lambda store, build, *parts: build()
    idx = read_index(R / "data" / "index.csv")
    row = idx[idx["segment_id"] == segment].iloc[0]
    seg = read_segment(row["path"], row)
    loop = load_loop(R / "control", seg.ts, cfg)
    loop = ds.configure_loop(loop, cfg, read_pid_info(R / "control" / "pid.json"), segment, seg.xy.shape[1])
    fc = {n: load_forecaster(n, cfg, R / "models", device="cpu", segment_id=segment)
          for n in ("persistence", "linear", "patchmlp")}
    warmup = max(f.warmup for f in fc.values())  # as the forecast stage writes it
    art = Artefacts(control_dir=R / "control", models_dir=R / "models", forecasts=fc, warmup=warmup, segment_id=segment)
    wanted = [name] + (["feedforward_adaptive"] if name == "supervised" else [])
    ctrls = build_controllers({**cfg, "controllers": wanted}, art, loop)
    order = ds.run_order([ds.as_sensed(c, loop) for c in ctrls])
    by = {c.name: c for c in order}
    t0 = time.process_time()
    try:
        r = ds.sense_one(by[name], seg.xy, loop, by)
        out = (f"converged: {r.iterations} runs, {r.windows} windows, {r.work:.1f} runs of the whole series"
               if r.windows > 1 else f"converged over the whole series in {r.iterations} runs")
    except ds.LoopDivergence as e:
        r, out = None, f"LoopDivergence: {e}"
    print(f"{segment} {name}{'' if memo else ' (no vet memo)'}: {out} [{time.process_time() - t0:.1f} s CPU]", flush=True)
    if r is not None:  # against the PID on the measured residual, over the samples the simulate stage scores
        from predictive_pointing.metrics import p2v, rms
        from predictive_pointing.realism import valid_from_of

        k0 = valid_from_of([loop], ctrls, seg.xy.shape[1])
        pid = ds.sense_one(by["traditional"], seg.xy, loop, by) if "traditional" in by else \
            ds.ResidualPID().direct(seg.xy, loop.noise, loop)
        mine, theirs = r.residual(seg.xy)[:, k0:], pid.residual(seg.xy)[:, k0:]
        print(f"  from sample {k0}: RMS x / y {rms(mine[0]):.4g} / {rms(mine[1]):.4g} (PID {rms(theirs[0]):.4g} / "
              f"{rms(theirs[1]):.4g}), P2V {p2v(mine[0]):.4g} / {p2v(mine[1]):.4g} (PID {p2v(theirs[0]):.4g} / "
              f"{p2v(theirs[1]):.4g}), raw P2V {p2v(seg.xy[0, k0:]):.4g} / {p2v(seg.xy[1, k0:]):.4g}", flush=True)


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="  %(message)s")
    for noisy in ("matplotlib", "numba", "torch"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    main(sys.argv[1], sys.argv[2], memo="--no-memo" not in sys.argv[3:])

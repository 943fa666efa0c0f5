"""LQG, the feedforward, the PIDs and the minimum-variance bound on a few twin minutes (issue 19).

Runs the package's own stages (prepare, tune, train, simulate, evaluate) on three small
datasets: the default twin (its 'gantry' line in one test minute), the 97 Hz line-onset
variant (config/variants/line_onset_97hz.yaml: the line starts at 25 s) and the band-limited,
noise-free line-onset variant (config/variants/bandlimited_line_onset.yaml). Each has one
training and two test minutes. Then, per minute and axis: the RMS gain of every controller,
the bound (the default order 512 and, for its truncation error, 1024), the fraction of the attainable
reduction each captures, the CPU cost per segment of lqg, lqg_adaptive and the bound, and the
streaming per-sample cost of lqg against Ts.

    nice -n 10 python docs/measurements/lqg/measure.py [--work /tmp/lqg_meas]

Writes docs/measurements/lqg/{results.md, minutes.csv, costs.csv}.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

HERE = Path(__file__).resolve().parent
CONTROLLERS = ["feedforward", "feedforward_adaptive", "lqg", "lqg_adaptive"]
DATASETS = {
    "twin": {"n_segments": 3, "novel_line_segments": [2]},
    "line_onset_97hz": {"seed": 314, "n_segments": 3, "novel_line_hz": 97.0, "novel_line_segments": [1, 2],
                        "novel_line_onset_s": 25.0, "mode_scale": 0.9},
    "bandlimited_line_onset": {"seed": 314, "n_segments": 3, "novel_line_hz": 97.0, "novel_line_segments": [1, 2],
                               "novel_line_onset_s": 25.0, "bandlimit": 0.25, "sensor_noise": 0.0},
}


def cli(*args, log):
    t0 = time.perf_counter()
    with open(log, "a") as fh:
        subprocess.run(["predictive-pointing", *args], check=True, stdout=fh, stderr=subprocess.STDOUT)
    return time.perf_counter() - t0


def run_dataset(name: str, synth: dict, work: Path) -> dict:
    res = work / name
    res.mkdir(parents=True, exist_ok=True)
    cfg = {"data": {"name": name, "synthetic": synth}, "predictors": ["linear", "patchmlp"],
           "controllers": CONTROLLERS}
    cfg_path = res / "config.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg))
    log = res / "stages.log"
    c = str(cfg_path)
    wall = {}
    wall["prepare"] = cli("prepare", "--config", c, "--out", str(res / "data"), log=log)
    index = str(res / "data" / "index.csv")
    wall["tune"] = cli("tune", "--config", c, "--index", index, "--out-dir", str(res / "control"), log=log)
    wall["train"] = cli("train", "--config", c, "--index", index, "--models-dir", str(res / "models"),
                        "--model", "all", "--threads", "1", "--no-progress", log=log)
    segs = pd.read_csv(index, dtype={"segment_id": str})
    test = list(segs.loc[segs["role"] == "test", "segment_id"])
    wall["simulate"] = cli("simulate", "--config", c, "--index", index, "--forecast", "--models-dir", str(res / "models"),
                           "--forecasts-dir", str(res / "forecasts"), "--sim-dir", str(res / "simulate"),
                           "--control-dir", str(res / "control"), "--threads", "1", "--segments", *test,
                           "--manifest", str(res / "simulate" / "manifest.json"), log=log)
    wall["evaluate"] = cli("evaluate", "--config", c, "--index", index, "--sim-dir", str(res / "simulate"),
                           "--out-dir", str(res), "--control-dir", str(res / "control"), log=log)
    return {"res": res, "index": index, "test": test, "wall": wall}


def costs_and_truncation(name: str, run: dict) -> tuple[list, list]:
    """CPU per segment of lqg / lqg_adaptive / the bound; the bound at order 1024 vs 512."""
    from predictive_pointing.bound import bound_horizon, h_step_rms
    from predictive_pointing.config import load_config
    from predictive_pointing.control import lqg
    from predictive_pointing.control.controllers import simulate_controllers
    from predictive_pointing.control.registry import Artefacts, load_loop
    from predictive_pointing.data.segments import read_index, read_segment

    cfg = load_config(str(run["res"] / "config.yaml"))
    idx = read_index(run["index"])
    costs, trunc = [], []
    for sid in run["test"]:
        row = idx[idx["segment_id"] == sid].iloc[0]
        seg = read_segment(row["path"], row)
        loop = load_loop(run["res"] / "control", seg.ts, cfg)
        art = Artefacts(control_dir=run["res"] / "control")
        t0 = time.process_time()
        design = lqg.design_from_config(cfg, art, loop)
        t_design = time.process_time() - t0
        for c in (lqg.LQG(design), lqg.AdaptiveLQG(design, loop.mirror_model, lqg.AdaptSettings.from_config(cfg),
                                                    lqg.LQGSettings.from_config(cfg))):
            t0 = time.process_time()
            simulate_controllers(seg.xy, loop, [c])
            costs.append({"dataset": name, "segment_id": sid, "what": c.name, "cpu_s": time.process_time() - t0,
                          "design_cpu_s": t_design})
        with np.load(run["res"] / "simulate" / f"{sid}.npz") as z:
            vf = int(z["valid_from"])
        h = bound_horizon(loop.timing.latency_samples)
        for i, axis in enumerate("xy"):
            t0 = time.process_time()
            b512 = h_step_rms(seg.xy[i], h, 512, vf)
            costs.append({"dataset": name, "segment_id": sid, "what": f"bound_{axis}", "cpu_s": time.process_time() - t0,
                          "design_cpu_s": float("nan")})
            b1024 = h_step_rms(seg.xy[i], h, 1024, vf)
            trunc.append({"dataset": name, "segment_id": sid, "axis": axis, "bound_512": b512, "bound_1024": b1024,
                          "rel_diff": (b512 - b1024) / b512, "n_samples": seg.xy.shape[1] - vf, "h": h})
    return costs, trunc


def streaming_cost(run: dict) -> dict:
    """Per-sample update of lqg (state space, one axis) vs the feedforward's FIR dot product (ns)."""
    from predictive_pointing.config import load_config
    from predictive_pointing.control import lqg
    from predictive_pointing.control.feedforward import FeedforwardFIR
    from predictive_pointing.control.registry import Artefacts, load_loop
    from predictive_pointing.data.segments import read_index, train_segment

    cfg = load_config(str(run["res"] / "config.yaml"))
    seg = train_segment(read_index(run["index"]))
    loop = load_loop(run["res"] / "control", seg.ts, cfg)
    design = lqg.design_from_config(cfg, Artefacts(control_dir=run["res"] / "control"), loop)
    ff = FeedforwardFIR.load(run["res"] / "control" / "feedforward.npz")
    z = seg.xy[0, :20000]
    step = design.streaming(0)
    t_lqg = np.empty(z.size)
    for k, v in enumerate(z):
        t0 = time.perf_counter_ns()
        step(v)
        t_lqg[k] = time.perf_counter_ns() - t0
    h = ff.h[0]
    buf = np.zeros(h.size)
    t_ff = np.empty(z.size)
    for k, v in enumerate(z):
        t0 = time.perf_counter_ns()
        buf[1:] = buf[:-1]
        buf[0] = v
        float(h @ buf)
        t_ff[k] = time.perf_counter_ns() - t0
    n_states = design.axes[0].Ac.shape[0]
    return {"lqg_states": n_states, "lqg_p50_us": np.percentile(t_lqg, 50) / 1e3, "lqg_p99_us": np.percentile(t_lqg, 99) / 1e3,
            "ff_taps": h.size, "ff_p50_us": np.percentile(t_ff, 50) / 1e3, "ff_p99_us": np.percentile(t_ff, 99) / 1e3,
            "ts_us": seg.ts * 1e6}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default="/tmp/lqg_meas")
    ap.add_argument("--datasets", nargs="*", default=list(DATASETS))
    args = ap.parse_args()
    work = Path(args.work)
    minutes, costs, trunc, walls, att = [], [], [], [], []
    stream = None
    for name in args.datasets:
        run = run_dataset(name, DATASETS[name], work)
        walls.append({"dataset": name, **{f"wall_{k}_s": v for k, v in run["wall"].items()}})
        seg = pd.read_csv(run["res"] / "tables" / "segments.csv", dtype={"segment_id": str})
        bound = pd.read_csv(run["res"] / "tables" / "bound.csv", dtype={"segment_id": str})
        red = pd.read_csv(run["res"] / "tables" / "reductions.csv")
        att.append(red[red["metric"] == "rms"].assign(dataset=name))
        base = seg[seg["controller"] == "traditional"].set_index(["segment_id", "axis"])["rms"]
        for r in seg.itertuples(index=False):
            b = bound.set_index(["segment_id", "axis"]).loc[(r.segment_id, r.axis)]
            pid = base.loc[(r.segment_id, r.axis)]
            minutes.append({"dataset": name, "segment_id": r.segment_id, "axis": r.axis, "controller": r.controller,
                            "g_rms": r.g_rms, "bound_gain": b["bound_gain"],
                            "fraction_attainable": (pid - r.rms) / (pid - b["bound_rms"]),
                            "under_bound": bool(r.rms < b["bound_rms"])})
        c, t = costs_and_truncation(name, run)
        costs += c
        trunc += t
        if stream is None:
            stream = streaming_cost(run)
    mdf = pd.DataFrame(minutes)
    mdf.to_csv(HERE / "minutes.csv", index=False, float_format="%.5g")
    cdf = pd.DataFrame(costs)
    cdf.to_csv(HERE / "costs.csv", index=False, float_format="%.5g")
    tdf, wdf, adf = pd.DataFrame(trunc), pd.DataFrame(walls), pd.concat(att, ignore_index=True)
    order = ["traditional", "linear", "patchmlp", "feedforward", "feedforward_adaptive", "lqg", "lqg_adaptive", "oracle"]
    lines = ["# LQG, feedforward, PIDs and the minimum-variance bound (measure.py)", "",
             f"Run: `python docs/measurements/lqg/measure.py` ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}), "
             "package stages on 1 training + 2 test minutes per dataset, default config otherwise; shared 2-core host.", "",
             "## RMS gain per minute and axis (residual RMS / raw RMS), and the bound", ""]
    piv = mdf.pivot_table(index=["dataset", "segment_id", "axis"], columns="controller", values="g_rms")
    cols = [c for c in order if c in piv.columns]
    bg = mdf.groupby(["dataset", "segment_id", "axis"])["bound_gain"].first()
    lines.append("| dataset | minute | axis | " + " | ".join(cols) + " | bound |")
    lines.append("|---|---|---|" + "---|" * (len(cols) + 1))
    for key, row in piv.iterrows():
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | " + " | ".join(f"{row[c]:.4f}" for c in cols)
                     + f" | {bg.loc[key]:.4f} |")
    lines += ["", "## Fraction of the attainable RMS reduction (PID = 0, bound = 1), per minute and axis", ""]
    fp = mdf.pivot_table(index=["dataset", "segment_id", "axis"], columns="controller", values="fraction_attainable")
    fcols = [c for c in cols if c != "traditional"]
    lines.append("| dataset | minute | axis | " + " | ".join(fcols) + " |")
    lines.append("|---|---|---|" + "---|" * len(fcols))
    for key, row in fp.iterrows():
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | " + " | ".join(f"{row[c]:.3f}" for c in fcols) + " |")
    ub = mdf[mdf["under_bound"]]
    lines += ["", f"Under the bound (order 512) in some minute: {len(ub)} rows: "
              + (", ".join(f"{r.controller} ({r.dataset} {r.segment_id} {r.axis}, gain {r.g_rms:.4f} vs {r.bound_gain:.4f})"
                           for r in ub.itertuples()) or "none"), "",
              "## The bound's estimation error: order 512 vs 1024 (relative difference of the bound RMS)", "",
              "| dataset | minute | axis | h | samples | bound 512 | bound 1024 | (512 - 1024) / 512 |", "|---|---|---|---|---|---|---|---|"]
    for r in tdf.itertuples():
        lines.append(f"| {r.dataset} | {r.segment_id} | {r.axis} | {r.h} | {r.n_samples} | {r.bound_512:.5g} | "
                     f"{r.bound_1024:.5g} | {r.rel_diff:.2e} |")
    lines += ["", "## CPU per 60 s segment (process time, one thread; both axes; shared host)", "",
              "| what | mean (s) | max (s) |", "|---|---|---|"]
    for what, g in cdf.groupby("what"):
        lines.append(f"| {what} | {g['cpu_s'].mean():.3f} | {g['cpu_s'].max():.3f} |")
    lines.append(f"| lqg design (identification + DARE, both axes) | {cdf['design_cpu_s'].mean():.3f} | "
                 f"{cdf['design_cpu_s'].max():.3f} |")
    lines += ["", "## Streaming per-sample cost (one axis, Python, perf_counter_ns)", "",
              f"lqg: {stream['lqg_states']} states, p50 {stream['lqg_p50_us']:.1f} us, p99 {stream['lqg_p99_us']:.1f} us; "
              f"feedforward FIR ({stream['ff_taps']} taps): p50 {stream['ff_p50_us']:.1f} us, p99 {stream['ff_p99_us']:.1f} us; "
              f"Ts = {stream['ts_us']:.0f} us.", "",
              "## Stage wall times (s)", "", wdf.to_markdown(index=False, floatfmt=".1f"), ""]
    (HERE / "results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

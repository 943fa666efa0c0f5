"""The bench measurement: every default controller and the LQG through the service on a test minute.

Run from the repository root after the quick workflow (``results/quick``), on a quiet machine:

    OPENBLAS_NUM_THREADS=1 python docs/measurements/bench/measure.py > docs/measurements/bench/measure.log

(``--seconds 20`` replays only the first 20 s; ``--controllers ...`` a subset; ``--engine onnx`` adds
the Patch-MLP's ONNX engine where ``patchmlp`` is listed). It exports the bundles of the listed
controllers from ``results/quick`` with the default controller list (``config/quick.yaml`` merged
over ``config/config.yaml``: feedforward, feedforward_adaptive, linear_adaptive, supervised, lqg)
into ``results/quick/export_bench``, makes the test minute (the quick twin with ``duration_s = 60``,
segment 2: a test segment of the generator the quick models were trained on), and per controller
starts ``serve`` in a subprocess on tcp://127.0.0.1, replays the minute one frame per Ts,
compares the commands with ``simulate_controllers`` (forecasters live, float64) and reads the
service's per-frame compute time. Prints the load (``uptime``) before and after and one table;
writes ``results.json`` beside this script (``--out``).
"""

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from predictive_pointing.config import load_config
from predictive_pointing.data import synthetic as syn
from predictive_pointing.deploy.export import export_bundles
from predictive_pointing.deploy.replay import round_trip, simulate_signal

HERE = Path(__file__).resolve().parent
RES = Path("results/quick")
#: the traditional PID, the deployable predictive PIDs of the quick run, the default controllers and the LQG
CONTROLLERS = ["traditional", "persistence", "linear", "feedforward", "feedforward_adaptive", "linear_adaptive",
               "supervised", "lqg", "patchmlp"]


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except OSError:
        return f"load average {os.getloadavg()}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="config/quick.yaml")
    ap.add_argument("--results", default=str(RES))
    ap.add_argument("--controllers", nargs="*", default=CONTROLLERS)
    ap.add_argument("--seconds", type=float, default=60.0, help="replay this much of the minute")
    ap.add_argument("--engine", nargs="*", default=["streaming"], help="Patch-MLP engines (streaming, onnx)")
    ap.add_argument("--out", default="results.json")
    ap.add_argument("--spin", action="store_true", help="serve --spin (busy-poll between frames)")
    args = ap.parse_args()
    res = Path(args.results)
    cfg = load_config(args.config)
    export = res / "export_bench"
    t0 = time.perf_counter()
    info = export_bundles(cfg, res, export, controllers=args.controllers)
    t_export = time.perf_counter() - t0
    params = dataclasses.replace(syn.SyntheticParams.from_config(cfg["data"]["synthetic"]), duration_s=60.0)
    seg = syn.generate_segment(params, 2)
    ts = seg.ts
    xy = seg.xy[:, : int(round(args.seconds / ts))]
    start = uptime()
    print("start:", start, flush=True)
    out = {"machine": {"cpus": os.cpu_count(), "uptime_start": start},
           "minute": {"samples": int(xy.shape[1]), "ts_s": ts, "source": f"the twin of {args.config}, duration_s 60, segment 2",
                      "seconds": xy.shape[1] * ts},
           "export": {"skipped": info["skipped"], "onnx_check": info["onnx_check"], "seconds": t_export},
           "controllers": {}}
    runs = [(c, "streaming") for c in args.controllers if c in info["bundles"]]
    runs += [("patchmlp", e) for e in args.engine if e != "streaming" and "patchmlp" in info["bundles"]]
    for name, engine in runs:
        t1 = time.perf_counter()
        want = simulate_signal(cfg, res, xy, ts, name)
        t_sim = time.perf_counter() - t1
        rep = round_trip(export / name, xy, ts, want, pace="ts", engine=engine, spin=args.spin)
        svc = rep["service"]
        row = {"engine": engine, "frames": rep["frames_sent"], "lost": rep["replies_out_of_order"],
               "skipped": svc["skipped"], "exit_status": rep["exit_status"],
               "max_abs_diff": rep["max_abs_diff"], "max_rel_diff": rep["max_rel_diff"],
               "rtt_p50_ms": 1e3 * rep["rtt_p50_s"], "rtt_p99_ms": 1e3 * rep["rtt_p99_s"],
               "rtt_p999_ms": 1e3 * rep["rtt_p999_s"], "rtt_over_ts": rep["rtt_over_ts"],
               "compute_p50_ms": 1e3 * svc["compute_p50_s"], "compute_p99_ms": 1e3 * svc["compute_p99_s"],
               "compute_p999_ms": 1e3 * svc["compute_p999_s"], "compute_max_ms": 1e3 * svc["compute_max_s"],
               "compute_over_ts": svc["compute_over_ts"], "simulate_s": t_sim, "uptime_after": uptime()}
        key = name if engine == "streaming" else f"{name}_{engine}"
        out["controllers"][key] = row
        print(key, json.dumps(row), flush=True)
    out["machine"]["uptime_end"] = uptime()
    print("end:", out["machine"]["uptime_end"], flush=True)
    (HERE / args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"\n{xy.shape[1]} samples ({xy.shape[1] * ts:.1f} s), Ts = {ts * 1e3:.3f} ms; start: {start}\n")
    print("| controller | max abs diff | max rel diff | round trip p50 / p99 / p99.9, ms | round trips over Ts | "
          "compute p50 / p99 / p99.9, ms | compute over Ts | frames lost |")
    print("|---|---|---|---|---|---|---|---|")
    for k, r in out["controllers"].items():
        print(f"| {k} | {r['max_abs_diff']:.1e} | {r['max_rel_diff']:.1e} | {r['rtt_p50_ms']:.3f} / "
              f"{r['rtt_p99_ms']:.3f} / {r['rtt_p999_ms']:.3f} | {r['rtt_over_ts']} | {r['compute_p50_ms']:.3f} / "
              f"{r['compute_p99_ms']:.3f} / {r['compute_p999_ms']:.3f} | {r['compute_over_ts']} | {r['lost']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

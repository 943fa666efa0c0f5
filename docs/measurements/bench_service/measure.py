"""Measure the bench service: parity over a whole test minute, round trip and compute per controller.

Run from the repository root after the quick workflow and its export:

    nice snakemake --cores 2 --configfile config/quick.yaml
    nice snakemake --cores 1 --configfile config/quick.yaml -- export
    nice python docs/measurements/bench_service/measure.py > docs/measurements/bench_service/measure.log

and for the LQG (not in the quick config's controllers; its config adds it):

    predictive-pointing export --config docs/measurements/bench_service/quick_lqg.yaml --results results/quick \
        --out results/quick/export_lqg --controllers lqg
    nice python docs/measurements/bench_service/measure.py --config docs/measurements/bench_service/quick_lqg.yaml \
        --export results/quick/export_lqg --controllers lqg --out results_lqg.json > docs/measurements/bench_service/measure_lqg.log

and for the time-varying controllers (issue 21; no forecaster needed, so ``quick_adaptive.yaml``
configures persistence only):

    predictive-pointing export --config docs/measurements/bench_service/quick_adaptive.yaml --results results/quick \
        --out results/quick/export_adaptive --controllers feedforward_adaptive supervised
    OPENBLAS_NUM_THREADS=1 nice python docs/measurements/bench_service/measure.py \
        --config docs/measurements/bench_service/quick_adaptive.yaml --export results/quick/export_adaptive \
        --controllers feedforward_adaptive supervised --out results_adaptive.json \
        > docs/measurements/bench_service/measure_adaptive.log

The test minute is the quick config's twin with ``duration_s = 60`` (segment 2, a test segment
of the same generator the quick models were trained on): the quick segments are 12 s long.
Each controller: ``serve`` in a subprocess on tcp://127.0.0.1, the minute replayed one frame
per Ts, commands compared with ``simulate_controllers`` (forecasters live), round trip and
the service's per-frame compute. Writes ``results.json`` beside this script.
"""

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.data import synthetic as syn
from predictive_pointing.deploy.replay import round_trip, simulate_signal

HERE = Path(__file__).resolve().parent
RES = Path("results/quick")
CONTROLLERS = ["traditional", "persistence", "linear", "feedforward", "patchmlp"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="config/quick.yaml")
    ap.add_argument("--export", default=str(RES / "export"))
    ap.add_argument("--controllers", nargs="*", default=CONTROLLERS)
    ap.add_argument("--out", default="results.json")
    args = ap.parse_args()
    export = Path(args.export)
    cfg = load_config(args.config)
    params = dataclasses.replace(syn.SyntheticParams.from_config(cfg["data"]["synthetic"]), duration_s=60.0)
    seg = syn.generate_segment(params, 2)
    xy, ts = seg.xy, seg.ts
    out = {"machine": {"cpus": os.cpu_count(), "load_average_start": list(os.getloadavg()),
                       "note": "2 cores shared by six agents working at the same time"},
           "minute": {"samples": int(xy.shape[1]), "ts_s": ts, "source": "quick twin, duration_s 60, segment 2"},
           "export": json.loads((export / "export.json").read_text()), "controllers": {}}
    runs = [(c, "streaming") for c in args.controllers] + ([("patchmlp", "onnx")] if "patchmlp" in args.controllers else [])
    for name, engine in runs:
        t0 = time.perf_counter()
        want = simulate_signal(cfg, RES, xy, ts, name)
        t_sim = time.perf_counter() - t0
        rep = round_trip(export / name, xy, ts, want, pace="ts", engine=engine)
        key = name if engine == "streaming" else f"{name}_onnx"
        svc = rep["service"]
        row = {
            "engine": engine, "frames": rep["frames_sent"], "lost": rep["replies_out_of_order"],
            "skipped": svc["skipped"], "exit_status": rep["exit_status"],
            "max_abs_diff": rep["max_abs_diff"], "max_rel_diff": rep["max_rel_diff"],
            "rtt_p50_ms": 1e3 * rep["rtt_p50_s"], "rtt_p99_ms": 1e3 * rep["rtt_p99_s"],
            "rtt_p999_ms": 1e3 * rep["rtt_p999_s"], "rtt_max_ms": 1e3 * rep["rtt_max_s"],
            "rtt_over_ts": rep["rtt_over_ts"],
            "latency_p99_ms": 1e3 * svc["latency_p99_s"], "compute_p50_ms": 1e3 * svc["compute_p50_s"],
            "compute_p99_ms": 1e3 * svc["compute_p99_s"], "compute_p999_ms": 1e3 * svc["compute_p999_s"],
            "compute_over_ts": svc["compute_over_ts"], "simulate_s": t_sim,
        }
        out["controllers"][key] = row
        print(key, json.dumps(row), flush=True)
    out["machine"]["load_average_end"] = list(os.getloadavg())
    (HERE / args.out).write_text(json.dumps(out, indent=2) + "\n")
    ts_ms = ts * 1e3
    print(f"\n| controller | max abs diff | max rel diff | round trip p50 / p99 / p99.9 ms | over Ts | "
          f"compute p99 ms (Ts = {ts_ms:.3f}) | compute over Ts | lost |")
    print("|---|---|---|---|---|---|---|---|")
    for k, r in out["controllers"].items():
        print(f"| {k} | {r['max_abs_diff']:.2e} | {r['max_rel_diff']:.2e} | {r['rtt_p50_ms']:.3f} / {r['rtt_p99_ms']:.3f}"
              f" / {r['rtt_p999_ms']:.3f} | {r['rtt_over_ts']} | {r['compute_p99_ms']:.3f} | {r['compute_over_ts']} | "
              f"{r['lost']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Patch-MLP compute per sample in one process, no socket: the bare streaming predictor
(``model/streaming.py``'s ``timed_stream``) and the bundle's whole per-sample controller
(predictor + reference + servo, ``deploy/runtime.py``), on the same 60 s twin minute, to tell
the service's overhead from the machine's load. Run after measure.py (same inputs):

    nice python docs/measurements/bench_service/stream_compare.py > docs/measurements/bench_service/stream_compare.log
"""

import dataclasses
import json
import os
import time

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.data import synthetic as syn
from predictive_pointing.deploy.runtime import load_controller
from predictive_pointing.model.streaming import timed_stream


def pct(a):
    a = np.asarray(a)[2000:] * 1e3  # after the window fills
    return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)),
            "p999_ms": float(np.percentile(a, 99.9)), "over_ts": int(np.sum(a > 0.244))}


def main():
    cfg = load_config("config/quick.yaml")
    p = dataclasses.replace(syn.SyntheticParams.from_config(cfg["data"]["synthetic"]), duration_s=60.0)
    xy = syn.generate_segment(p, 2).xy[:, :60000]
    ctl = load_controller("results/quick/export/patchmlp")
    out = {"samples": int(xy.shape[1]), "load_average_start": list(os.getloadavg()),
           "note": "2 cores shared by six agents; nice"}
    res = timed_stream(ctl.predictor.sp, xy)
    out["bare_streaming_compute"] = pct(res["compute_s"])
    out["bare_streaming_latency"] = pct(res["latency_s"])
    ctl.reset()
    comp = np.empty(xy.shape[1])
    clock = time.perf_counter
    for k, (x, y) in enumerate(zip(xy[0].tolist(), xy[1].tolist())):
        t0 = clock()
        ctl.step(x, y)
        ctl.background()
        comp[k] = clock() - t0
    out["bundle_controller_compute"] = pct(comp)
    out["load_average_end"] = list(os.getloadavg())
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()

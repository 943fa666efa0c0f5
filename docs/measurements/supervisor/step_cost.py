"""Per-sample cost of ``StreamingSupervisor.step`` alone, in one process (no socket, no candidates' own steps).

    OPENBLAS_NUM_THREADS=1 python docs/measurements/supervisor/step_cost.py [SECONDS] [REPEATS] [REV]

The candidates' commands (traditional PID, adaptive feedforward) are computed once by the batch
controllers on the 'transient' signal class (tests/helpers/signal_classes.py); the step is then
fed as the bench service feeds it: the frame and the PID's command as Python float tuples, the
learned command as a numpy array, ``valid=(True, True)``. Prints p50 / p99 / p99.9 of the step in microseconds and
``uptime`` before and after; also checks that the commands equal ``Supervisor.run``'s. With REV (a git
revision), ``supervisor_streaming.py`` of that revision is timed too, alternating with today's per repeat.
"""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests" / "helpers"))
import signal_classes as sc  # noqa: E402

from predictive_pointing.config import schema_default  # noqa: E402
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf  # noqa: E402
from predictive_pointing.control.adaptive import AdaptSettings, AdaptiveFeedforward  # noqa: E402
from predictive_pointing.control.controllers import Loop, TraditionalPID  # noqa: E402
from predictive_pointing.control.supervisor import Supervisor  # noqa: E402
from predictive_pointing.control.supervisor_streaming import StreamingSupervisor  # noqa: E402

TS = 0.244e-3


def main(argv):
    seconds = float(argv[0]) if argv else 5.0
    repeats = int(argv[1]) if len(argv) > 1 else 3
    forms = {"now": StreamingSupervisor}
    if len(argv) > 2:
        import types

        src = subprocess.run(["git", "show", f"{argv[2]}:src/predictive_pointing/control/supervisor_streaming.py"],
                             capture_output=True, text=True, check=True).stdout
        mod = types.ModuleType("predictive_pointing.control._supervisor_streaming_rev")
        mod.__package__ = "predictive_pointing.control"
        exec(compile(src, "supervisor_streaming_rev.py", "exec"), mod.__dict__)
        forms[argv[2]] = mod.StreamingSupervisor
    loop = Loop(ts=TS, timing=TimingModel(TS), mirror=mirror_tf(200.0, 0.35, TS), gains=PIDGains(0.5, 0.23, 2.4e-4))
    c = sc.make("transient", duration_s=seconds)
    fir = fit_feedforward(c.train, loop.mirror_model, loop.timing.latency_samples, taps=32)
    keys = ["enabled", "mode", "memory_ms", "block", "blend", "prior_samples", "anchor", "max_condition", "holdout",
            "trust", "crossfade"]
    s = AdaptSettings.from_config({k: schema_default(f"adaptive.feedforward.{k}") for k in keys})
    xy = c.test
    done = {"traditional": TraditionalPID().run(xy, loop, {}),
            "feedforward_adaptive": AdaptiveFeedforward(fir, s, True).run(xy, loop, {})}
    sup = Supervisor("feedforward_adaptive", *(schema_default(f"supervisor.{k}") for k in
                     ("window_ms", "ratio", "dwell_ms", "blend_ms", "fallback_hold_ms")),
                     guard=schema_default("supervisor.guard"))
    want = sup.run(xy, loop, done).command
    up, ul = done["traditional"].command, done["feedforward_adaptive"].command
    n = xy.shape[1]
    frames = list(zip(xy[0].tolist(), xy[1].tolist()))
    ups = list(zip(up[0].tolist(), up[1].tolist()))
    uls = [ul[:, k].copy() for k in range(n)]
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    clock = time.perf_counter
    for _ in range(repeats):
        for label, cls in forms.items():
            st = cls.from_supervisor(sup, loop)
            t = np.empty(n)
            got = np.empty((2, n))
            for k in range(n):
                t0 = clock()
                u = st.step(frames[k], ups[k], uls[k], valid=(True, True))  # as deploy/runtime.py calls it
                t[k] = clock() - t0
                got[:, k] = u
            assert np.array_equal(got, want), f"{label}: streaming != batch"
            q = lambda p: 1e6 * float(np.percentile(t, p))  # noqa: E731
            print(f"{label:>8s}: {n} samples, step p50 {q(50):.1f} us, p99 {q(99):.1f} us, p99.9 {q(99.9):.1f} us, "
                  f"events {len(st.events)}", flush=True)
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main(sys.argv[1:])

"""The march's projection against what the march then takes (test_downstream's early-stop loop).

    OMP_NUM_THREADS=1 python docs/measurements/safe_adaptation/downstream_march/projection.py > .../projection.txt

The static feedforward at a loop gain near 1 (tests/helpers/sensed_loops: the true mirror 5 % slower than the
model), 3000 samples, tolerance 1e-14: with the default cap the march stops early (its projection when it had
spent MARCH_JUDGE of the cap); with the cap lifted it runs to the end (what it really took).
"""
import sys
from pathlib import Path

sys.path[:0] = [str(Path(__file__).resolve().parents[4] / "tests" / "helpers")]
from sensed_loops import TS, loop, make_fir, signal  # noqa: E402

from predictive_pointing.control import downstream as ds  # noqa: E402
from predictive_pointing.control import downstream_faults as dsf  # noqa: E402
from predictive_pointing.control.controllers import Feedforward  # noqa: E402
from predictive_pointing.control.mirror import mirror_tf  # noqa: E402

fir = make_fir()
d = signal(3000, seed=5)
near = loop(true=mirror_tf(230.0 * 0.95, 0.3, TS))
for mi in (1, 2, 3):
    try:
        r = ds.relax(Feedforward(fir), d, None, near, tol=1e-14, max_iter=mi)
        print(f"max_iter {mi}: converged, {r.windows} windows, {r.iterations} runs, {r.work:.1f} whole")
    except ds.LoopDivergence as e:
        print(f"max_iter {mi}: {e}")
dsf.MARCH_JUDGE, dsf.MARCH_WORK = 10.0, 1e6  # the cap lifted
for mi in (1, 3):
    r = ds.relax(Feedforward(fir), d, None, near, tol=1e-14, max_iter=mi)
    print(f"max_iter {mi}, uncapped: {r.windows} windows, {r.iterations} runs, {r.work:.1f} runs of the whole series")

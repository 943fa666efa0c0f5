"""The supervisor's return after a trip on an invalid frame (``supervisor.fault_hold_ms``) on the signal classes.

    nice -n 10 python docs/measurements/faults/supervisor_return.py > docs/measurements/faults/supervisor_return.txt

For each signal class of tests/helpers/signal_classes.py (2.5 s test minutes, the 200 Hz / 0.35
mirror, a 32-tap static feedforward fitted on the class's training minute, the adaptive feedforward
on it as the candidate), every fault kind of config/faults.yaml injected alone at three start times
(1.0, 1.13, 1.37 s: the residuals' signs at the onset differ), plus steps held 50 / 100 ms, with the
default actuator limits and detector: the supervisor's RMS over the fault window and over the
100 ms after, relative to the traditional PID's (about the PID's fault-free mean), with
``fault_hold_ms`` null (the wait of any trip, 250 ms: the release before) and the default 0 (a
comparison window after the last invalid frame, 50 ms). Per class and setting: cells worse than
the PID by more than 1e-4 relative (the DAC's rounding), the worst, and the median; for the worst
cells, in braces, the same window of the fault-free run (supervisor vs PID there: a short window
is a coin flip even without a fault).
"""
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests" / "helpers"))
import signal_classes as sc  # noqa: E402

from predictive_pointing.config import load_config  # noqa: E402
from predictive_pointing.control import PIDGains, TimingModel, fit_feedforward, mirror_tf  # noqa: E402
from predictive_pointing.control import faults as F  # noqa: E402
from predictive_pointing.control.actuator import Actuator  # noqa: E402
from predictive_pointing.control.adaptive import AdaptiveFeedforward  # noqa: E402
from predictive_pointing.control.controllers import Loop, TraditionalPID, frames_seen, simulate_controllers  # noqa: E402
from predictive_pointing.control.supervisor import Supervisor  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
STARTS = (1.0, 1.13, 1.37)
HOLDS = (None, 0.0)


def supervisor(cfg, fault_hold_ms):
    return Supervisor.from_config(cfg, fault_hold_ms=fault_hold_ms)


def specs():
    items = yaml.safe_load((ROOT / "config/faults.yaml").read_text())["faults"]["inject"]
    items = items + [{"kind": "step", "duration_ms": 50.0, "magnitude": 0.5}, {"kind": "step", "duration_ms": 100.0, "magnitude": 0.5}]
    for start in STARTS:
        for d in items:
            yield F.FaultSpec.from_dict({**d, "start_s": start})


def main():
    cfg = load_config()
    sups = {h: supervisor(cfg, h) for h in HOLDS}
    for name in sc.CLASSES:
        c = sc.make(name, duration_s=2.5)
        lp = Loop(ts=c.ts, timing=TimingModel(c.ts), mirror=mirror_tf(200.0, 0.35, c.ts), gains=PIDGains(0.5, 0.23, 2.4e-4))
        fir = fit_feedforward(c.train, lp.mirror_model, lp.timing.latency_samples, taps=32)
        ctrls = [TraditionalPID(), AdaptiveFeedforward.from_config(fir, cfg)]
        xy = c.test
        act = Actuator().centred(xy)
        clean = simulate_controllers(xy, replace(lp, measured=xy, valid=np.ones(xy.shape, bool), detector=F.Detector(),
                                                 actuator=act), ctrls)
        mu = np.mean(clean.results["traditional"].residual(xy)[:, clean.valid_from:], axis=1)[:, None]
        cl = replace(lp, measured=None, valid=np.ones(xy.shape, bool), detector=None, actuator=act)
        r_pc = clean.results["traditional"].residual(xy) - mu
        r_sc = {h: xy - sup.run(xy, cl, clean.results).mirror - mu for h, sup in sups.items()}
        after = int(round(0.1 / c.ts))
        rel = {h: [] for h in HOLDS}
        for spec in specs():
            fr = F.inject(xy, [spec], c.ts)
            fl = replace(lp, measured=fr.measured, valid=fr.valid, detector=F.Detector(), actuator=act)
            done = simulate_controllers(fr.truth, fl, ctrls).results
            seen, valid = frames_seen(fr.truth, fl)
            aware = replace(fl, measured=None, valid=valid, detector=None, actuator=act)
            _, a, b = fr.windows[0]
            r_p = done["traditional"].residual(fr.truth) - mu
            for h, sup in sups.items():
                r_s = fr.truth - sup.run(seen, aware, done).mirror - mu
                for i in range(2):
                    for lo, hi, win in ((a, b, "fault"), (b, min(b + after, xy.shape[1]), "after")):
                        q = np.sqrt(np.mean(r_s[i, lo:hi] ** 2)) / np.sqrt(np.mean(r_p[i, lo:hi] ** 2)) - 1
                        q0 = np.sqrt(np.mean(r_sc[h][i, lo:hi] ** 2)) / np.sqrt(np.mean(r_pc[i, lo:hi] ** 2)) - 1
                        rel[h].append((q, f"{spec.kind} {spec.duration_ms:g} ms at {spec.start_s} s {'xy'[i]} {win}"
                                          f" {{{100 * q0:+.1f} %}}"))
        for h in HOLDS:
            q = np.array([v for v, _ in rel[h]])
            worse = [(v, lab) for v, lab in rel[h] if v > 1e-4]
            txt = "; ".join(f"{lab} {100 * v:+.3f} %" for v, lab in sorted(worse, reverse=True)[:6])
            print(f"{name:11s} fault_hold_ms {str(h):5s}: {len(q)} cells, worse than the PID (> 1e-4) in {len(worse)}, "
                  f"worst {100 * q.max():+.3f} %, median {100 * np.median(q):+.3f} %" + (f"  [{txt}]" if txt else ""))
        sys.stdout.flush()


if __name__ == "__main__":
    main()

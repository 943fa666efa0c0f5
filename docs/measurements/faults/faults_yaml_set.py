"""The supervisor vs the traditional PID on every fault of config/faults.yaml, on both twin variants of run_study.py.

    nice -n 10 python docs/measurements/faults/faults_yaml_set.py > docs/measurements/faults/faults_yaml_set.txt

As run_study.py (2 test segments x their first 3 s, the default actuator limits and detector), but
with config/faults.yaml's inject list (each fault alone, start_s moved to 1.0 s so that it fits the
3 s) and only the candidates the supervisor needs (traditional PID, feedforward_adaptive). Per
fault and window (the fault's, the 100 ms after): the worst (supervised / PID - 1) of RMS over
segments and axes (about the fault-free PID's mean, as tables/faults.csv), and the worst P2V, with
``supervisor.fault_hold_ms`` null (the wait of any trip, the release before) and the default 0.
"""
import copy
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from predictive_pointing.config import load_config
from predictive_pointing.control import faults as F
from predictive_pointing.control.actuator import Actuator
from predictive_pointing.control.controllers import frames_seen, simulate_controllers
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop
from predictive_pointing.control.supervisor import Supervisor
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.realism import select_segments

VARIANTS = {"quick": ("config/quick.yaml", "results/quick"),
            "bandlimited": ("config/variants/bandlimited.yaml", "results/variant_bandlimited")}
HOLDS = (None, 0.0)


def supervisor(cfg, fault_hold_ms):
    return Supervisor.from_config(cfg, fault_hold_ms=fault_hold_ms)


def main():
    items = yaml.safe_load(Path("config/faults.yaml").read_text())["faults"]["inject"]
    specs = [F.FaultSpec.from_dict({**d, "start_s": 1.0}) for d in items]
    for variant, (config, results) in VARIANTS.items():
        cfg = load_config(config)
        ccfg = copy.deepcopy(cfg)
        ccfg["controllers"] = ["feedforward_adaptive"]
        det = F.Detector.from_config(cfg)
        sups = {h: supervisor(cfg, h) for h in HOLDS}
        worst = {}
        for r in select_segments(read_index(f"{results}/data/index.csv"), 2):
            seg = read_segment(r["path"], r)
            n = int(round(3.0 / seg.ts))
            xy = seg.xy[:, :n]
            loop = load_loop(f"{results}/control", seg.ts, cfg)
            art = Artefacts(control_dir=Path(results, "control"), models_dir=Path(results, "models"), forecasts={},
                            warmup=0, segment_id=seg.segment_id)
            ctrls = build_controllers(ccfg, art, loop)
            act = (Actuator.from_config(cfg) or Actuator()).centred(xy)
            c = simulate_controllers(xy, replace(loop, measured=xy, valid=np.ones(xy.shape, bool), detector=det,
                                                 actuator=act), ctrls)
            mu = np.mean(c.results["traditional"].residual(xy)[:, c.valid_from:], axis=1)[:, None]
            for spec in specs:
                fr = F.inject(xy, [spec], seg.ts)
                fl = replace(loop, measured=fr.measured, valid=fr.valid, detector=det, actuator=act)
                done = simulate_controllers(fr.truth, fl, ctrls).results
                seen, valid = frames_seen(fr.truth, fl)
                aware = replace(fl, measured=None, valid=valid, detector=None, actuator=act)
                _, a, b = fr.windows[0]
                e = min(n, b + int(round(0.1 / seg.ts)))
                r_p = done["traditional"].residual(fr.truth) - mu
                label = f"{spec.kind} {spec.duration_ms:g} ms" + (f" rate {spec.rate:g}" if spec.rate < 1 else "")
                for h, sup in sups.items():
                    r_s = fr.truth - sup.run(seen, aware, done).mirror - mu
                    for i in range(2):
                        for win, lo, hi in (("fault", a, b), ("after", b, e)):
                            q = np.sqrt(np.mean(r_s[i, lo:hi] ** 2)) / np.sqrt(np.mean(r_p[i, lo:hi] ** 2)) - 1
                            p = np.ptp(r_s[i, lo:hi]) / np.ptp(r_p[i, lo:hi]) - 1 if np.ptp(r_p[i, lo:hi]) > 0 else 0.0
                            key = (label, win, h)
                            old = worst.get(key, (-np.inf, -np.inf, []))
                            worst[key] = (max(old[0], q), max(old[1], p), old[2] + [q])
        print(f"===== {variant}: worst (supervised / PID - 1) over 2 segments x 2 axes, RMS [P2V], %; "
              "fault_hold_ms null | 0 (default) =====")
        for label in dict.fromkeys(k[0] for k in worst):
            cells = []
            for win in ("fault", "after"):
                v = [worst[(label, win, h)] for h in HOLDS]
                cells.append(f"{win}: " + " | ".join(f"{100 * q:+8.4f} [{100 * p:+7.2f}]" for q, p, _ in v))
            print(f"{label:26s} " + "   ".join(cells))
        for h in HOLDS:
            q = np.array([x for (lab, win, hh), (_, _, qs) in worst.items() if hh == h for x in qs])
            print(f"   fault_hold_ms {h}: RMS worse than the PID (> 1e-6) in {int((q > 1e-6).sum())} of {q.size} cells, "
                  f"median {100 * np.median(q):+.3f} %")
        print()


if __name__ == "__main__":
    main()

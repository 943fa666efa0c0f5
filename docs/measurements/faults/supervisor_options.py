"""Options for the supervisor's fault windows that did not land, measured on run_study.py's cases.

    nice -n 10 python docs/measurements/faults/supervisor_options.py > docs/measurements/faults/supervisor_options.txt

The default faults.inject set and the windup check on both twin variants (2 test segments x 3 s,
the default actuator limits and detector, candidates simulated once per case as the study does),
the supervisor rerun on them:

* ``committed``: the default settings (``fault_hold_ms`` 0);
* ``trip at j + 2``: an invalid frame ``j`` trips at ``j + floor(delay / Ts)``, one sample before
  it is measured (``ceil``): what the traditional PID's linearly interpolated reference
  ``d(k Ts - delay)`` already mixes in, but not a causal supervisor (an upper bound for "detection
  one sample earlier");
* ``saturation trips soft``: the saturation trips wait ``fault_wait`` too (the evidenced return).

Then, per windup cell where the candidate had the mirror: the excess sum of squares up to the
transfer, and over the rest of the window the candidate alone (its own residual through the
actuator) and the per-sample better of the two minus the PID: what any selector could win back.
"""
import copy
from dataclasses import replace
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.control import faults as F
from predictive_pointing.control import supervisor as S
from predictive_pointing.control.actuator import Actuator
from predictive_pointing.control.controllers import frames_seen, simulate_controllers
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.realism import select_segments

VARIANTS = {"quick": ("config/quick.yaml", "results/quick"),
            "bandlimited": ("config/variants/bandlimited.yaml", "results/variant_bandlimited")}


class EarlyTrip(S.Supervisor):
    @staticmethod
    def invalid_trips(loop, shape):
        n, lag = shape[1], S.target_lag(loop) - 1
        out = np.zeros(shape, dtype=bool)
        if loop.valid is not None and not np.all(loop.valid):
            kb = np.zeros(shape, dtype=bool)
            kb[:, lag:] = ~np.asarray(loop.valid, dtype=bool)[:, : n - lag]
            out |= kb.any(axis=0, keepdims=True)
        return out


class SoftSaturation(S.Supervisor):
    def invalid_trips(self, loop, shape):
        return S.Supervisor.invalid_trips(loop, shape) | self._sat

    def saturation_trips(self, done, loop, shape, r_p=None, r_l=None):
        self._sat = S.Supervisor.saturation_trips(self, done, loop, shape, r_p, r_l)
        return np.zeros(shape, dtype=bool)


def build(cls, cfg):
    return cls.from_config(cfg)


def cases(cfg, xy, ts, p2v_raw):
    act = (Actuator.from_config(cfg) or Actuator()).centred(xy)
    for spec in F.specs_from_config(cfg):
        fr = F.inject(xy, [spec], ts)
        yield spec.kind, fr.truth, fr.measured, fr.valid, act, fr.windows[0][1:]
    w = cfg["faults"]["windup"]
    act_w = replace(Actuator.from_config(cfg) or Actuator(), stroke=float(w["stroke_p2v"] * np.max(p2v_raw))).centred(xy)
    a, b = F.FaultSpec("step", w["start_s"], w["hold_ms"]).window(ts, xy.shape[1])
    truth = xy.copy()
    truth[:, a:b] += w["step_p2v"] * p2v_raw[:, None]
    yield "windup", truth, truth, np.ones(xy.shape, bool), act_w, (a, b)


def main():
    for variant, (config, results) in VARIANTS.items():
        cfg = load_config(config)
        ccfg = copy.deepcopy(cfg)
        ccfg["controllers"] = ["feedforward_adaptive"]
        det = F.Detector.from_config(cfg)
        sups = {"committed": build(S.Supervisor, cfg), "trip at j + 2": build(EarlyTrip, cfg),
                "saturation trips soft": build(SoftSaturation, cfg)}
        rel = {k: [] for k in sups}
        bounds = []
        for r in select_segments(read_index(f"{results}/data/index.csv"), 2):
            seg = read_segment(r["path"], r)
            n = int(round(3.0 / seg.ts))
            xy = seg.xy[:, :n]
            loop = load_loop(f"{results}/control", seg.ts, cfg)
            art = Artefacts(control_dir=Path(results, "control"), models_dir=Path(results, "models"), forecasts={},
                            warmup=0, segment_id=seg.segment_id)
            ctrls = build_controllers(ccfg, art, loop)
            mus = {}
            for kind, truth, measured, valid, act, (a, b) in cases(cfg, xy, seg.ts, np.ptp(seg.xy, axis=1)):
                if id(act) not in mus:
                    c = simulate_controllers(xy, replace(loop, measured=xy, valid=np.ones(xy.shape, bool), detector=det,
                                                         actuator=act), ctrls)
                    mus[id(act)] = np.mean(c.results["traditional"].residual(xy)[:, c.valid_from:], axis=1)[:, None]
                mu = mus[id(act)]
                fl = replace(loop, measured=measured, valid=valid, detector=det, actuator=act)
                done = simulate_controllers(truth, fl, ctrls).results
                seen, v = frames_seen(truth, fl)
                aware = replace(fl, measured=None, valid=v, detector=None, actuator=act)
                e = min(n, b + int(round(0.1 / seg.ts)))
                r_p = done["traditional"].residual(truth) - mu
                for name, sup in sups.items():
                    res = sup.run(seen, aware, done)
                    r_s = truth - res.mirror - mu
                    for i in range(2):
                        for win, lo, hi in (("fault", a, b), ("after", b, e)):
                            q = np.sqrt(np.mean(r_s[i, lo:hi] ** 2)) / np.sqrt(np.mean(r_p[i, lo:hi] ** 2)) - 1
                            rel[name].append((q, f"{seg.segment_id} {kind} {'xy'[i]} {win}"))
                        if name == "committed" and kind == "windup" and res.extra["active"][i, a - 1] > 0:
                            ev = res.events
                            kt = int(ev[(ev["axis"] == "xy"[i]) & (ev["event"] == S.TRIP) & (ev["sample"] >= a)]["sample"].min())
                            r_l = done["feedforward_adaptive"].residual(truth)[i] - mu[i]
                            rest = slice(kt + 2, b)
                            sat = np.mean(done["feedforward_adaptive"].extra["saturated"][i, rest] > 0)
                            bounds.append(f"{seg.segment_id} windup {'xy'[i]}: excess up to the transfer "
                                          f"{np.sum(r_s[i, a:kt + 2] ** 2 - r_p[i, a:kt + 2] ** 2):+.1f}; rest of the window: "
                                          f"candidate alone {np.sum(r_l[rest] ** 2 - r_p[i, rest] ** 2):+.1f}, per-sample better "
                                          f"of the two {np.sum(np.minimum(r_l[rest] ** 2, r_p[i, rest] ** 2) - r_p[i, rest] ** 2):+.1f}"
                                          f" (candidate on a limit {sat:.2f} of it)")
        print(f"===== {variant} =====")
        base = dict((lab, q) for q, lab in rel["committed"])
        for name, vals in rel.items():
            q = np.array([x for x, _ in vals])
            worse = sorted(((x, lab) for x, lab in vals if x > 1e-6), reverse=True)
            print(f"{name:22s}: RMS worse than the PID in {len(worse)} of {len(q)} cells"
                  + "".join(f"; {lab} {100 * x:+.4f} %" for x, lab in worse[:4])
                  + f"; median {100 * np.median(q):+.3f} %")
            if name != "committed":
                diff = sorted(((x - base[lab], lab) for x, lab in vals), key=lambda t: -abs(t[0]))[:4]
                print("   largest changes vs committed (points of %): "
                      + "; ".join(f"{lab} {100 * base[lab]:+.3f} -> {100 * (base[lab] + d):+.3f}" for d, lab in diff))
        print("\n".join(bounds))
        print()


if __name__ == "__main__":
    main()

"""Where the supervisor's residual differs from the traditional PID's in the faults study's windows.

    nice -n 10 python docs/measurements/faults/why_worse.py > docs/measurements/faults/why_worse.txt

For each twin variant of run_study.py (2 test segments x 3 s, the default faults.inject set, the
default actuator limits and detector), the supervisor and its candidates (traditional PID,
feedforward_adaptive) are simulated as the study does; per fault, axis and window (the fault's
and the 100 ms after) the excess of the supervisor's sum of squared residuals over the PID's
(about the fault-free PID's mean, as tables/faults.csv) is split by when it arose:

* ``before``: samples up to the first trip inside the window (for the 100 ms after a step: the
  step's removal), the first sample the supervisor knows of it (an invalid frame ceil(delay / Ts)
  after it arrived); the mirror is the one it had;
* ``transfer``: the sample after the trip (the mirror still carries the learned commands' state);
* ``pid``: from the second sample after the trip until the learned candidate takes the mirror back:
  the PID's mirror (to the DAC's rounding);
* ``back``: from that return (``supervisor.fault_hold_ms``: a comparison window of valid frames after
  the last invalid one) to the window's end, crossfade and any later trip included.

Only cells where the supervisor is worse than the PID (RMS or P2V, relative 1e-9) are listed.
"""
import copy
from dataclasses import replace
from pathlib import Path

import numpy as np

from predictive_pointing.config import load_config
from predictive_pointing.control import faults as F
from predictive_pointing.control.actuator import Actuator
from predictive_pointing.control.controllers import simulate_controllers
from predictive_pointing.control.registry import Artefacts, build_controllers, load_loop
from predictive_pointing.data.segments import read_index, read_segment
from predictive_pointing.realism import select_segments

VARIANTS = {"quick": ("config/quick.yaml", "results/quick"),
            "bandlimited": ("config/variants/bandlimited.yaml", "results/variant_bandlimited")}


def cases(cfg, xy, ts, p2v_raw):
    """(label, truth, measured, valid, actuator, window) of each fault and the windup check, as study_segment."""
    act = (Actuator.from_config(cfg) or Actuator()).centred(xy)
    ones = np.ones(xy.shape, bool)
    out = []
    for spec in F.specs_from_config(cfg):
        fr = F.inject(xy, [spec], ts)
        out.append((spec.kind, fr.truth, fr.measured, fr.valid, act, fr.windows[0][1:], (xy, act)))
    w = cfg["faults"]["windup"]
    act_w = replace(Actuator.from_config(cfg) or Actuator(), stroke=float(w["stroke_p2v"] * np.max(p2v_raw))).centred(xy)
    a, b = F.FaultSpec("step", w["start_s"], w["hold_ms"]).window(ts, xy.shape[1])
    truth = xy.copy()
    truth[:, a:b] += w["step_p2v"] * p2v_raw[:, None]
    out.append(("windup", truth, truth, ones, act_w, (a, b), (xy, act_w)))
    return out


def main():
    for variant, (config, results) in VARIANTS.items():
        cfg = load_config(config)
        ccfg = copy.deepcopy(cfg)
        ccfg["controllers"] = ["feedforward_adaptive", "supervised"]
        det = F.Detector.from_config(cfg)
        idx = read_index(f"{results}/data/index.csv")
        print(f"===== {variant} =====")
        for r in select_segments(idx, 2):
            seg = read_segment(r["path"], r)
            n = int(round(3.0 / seg.ts))
            xy = seg.xy[:, :n]
            loop = load_loop(f"{results}/control", seg.ts, cfg)
            art = Artefacts(control_dir=Path(results, "control"), models_dir=Path(results, "models"), forecasts={},
                            warmup=0, segment_id=seg.segment_id)
            ctrls = build_controllers(ccfg, art, loop)
            cleans = {}
            for label, truth, measured, valid, act, (a, b), (clean_xy, clean_act) in cases(cfg, xy, seg.ts, np.ptp(seg.xy, axis=1)):
                key = id(clean_act)
                if key not in cleans:
                    c = simulate_controllers(clean_xy, replace(loop, measured=clean_xy, valid=np.ones(xy.shape, bool),
                                                               detector=det, actuator=clean_act), ctrls)
                    cleans[key] = np.mean(c.results["traditional"].residual(clean_xy)[:, c.valid_from:], axis=1)
                mu = cleans[key]
                sim = simulate_controllers(truth, replace(loop, measured=measured, valid=valid, detector=det, actuator=act),
                                           ctrls).results
                sup = sim["supervised"]
                r_s = sup.residual(truth) - mu[:, None]
                r_p = sim["traditional"].residual(truth) - mu[:, None]
                ev = sup.events
                e = min(n, b + int(round(0.1 / seg.ts)))
                for i, axis in enumerate("xy"):
                    for name, lo, hi in (("fault", a, b), ("after", b, e)):
                        trips = ev[(ev["event"] == "guard trip") & (ev["axis"] == axis) & (ev["sample"] >= lo)
                                   & (ev["sample"] < hi)]["sample"]  # the first trip inside this window
                        kt = int(trips.min()) if len(trips) else None
                        rs, rp = r_s[i, lo:hi], r_p[i, lo:hi]
                        d_rms = np.sqrt(np.mean(rs**2)) / np.sqrt(np.mean(rp**2)) - 1
                        d_p2v = np.ptp(rs) / np.ptp(rp) - 1 if np.ptp(rp) > 0 else 0.0
                        if d_rms <= 1e-9 and d_p2v <= 1e-9:
                            continue
                        ex = rs**2 - rp**2
                        ks = np.arange(lo, hi)
                        act = sup.extra["active"][i]
                        back = np.flatnonzero(act[kt:] > 0) if kt is not None else np.empty(0, int)
                        k1 = kt + int(back[0]) if back.size else n
                        parts = {"before": ks <= (kt if kt is not None else -1), "transfer": ks == (kt + 1 if kt is not None else -1)}
                        parts["back"] = ks >= k1
                        parts["pid"] = ~(parts["before"] | parts["transfer"] | parts["back"])
                        if kt is None:
                            parts = {"no trip in the window": ks >= lo}
                        share = sup.extra["active"][i, lo - 1]
                        split = ", ".join(f"{k} {ex[m].sum():+.4f} ({int(m.sum())} samples)" for k, m in parts.items())
                        late = parts.get("pid", np.zeros(ks.shape, bool))
                        late_txt = ""
                        if late.any():
                            late_txt = (f"; on the PID: RMS {np.sqrt(np.mean(rs[late] ** 2)):.4f} vs {np.sqrt(np.mean(rp[late] ** 2)):.4f}"
                                        f", max |r_s - r_p| {np.max(np.abs(rs[late] - rp[late])):.1e}")
                        ret = f"back {(k1 - kt) * seg.ts * 1e3:.1f} ms after that trip" if kt is not None and k1 < n else "not back"
                        print(f"{seg.segment_id} {label:8s} {axis} {name:5s}: RMS {100 * d_rms:+.4f} %, P2V {100 * d_p2v:+.4f} %; "
                              f"learned share before the window {share:.2f}, first trip {'-' if kt is None else kt - lo:>3} samples into "
                              f"the window, {ret}; excess sum of squares: {split}{late_txt}")
        print()


if __name__ == "__main__":
    main()

"""Recovery after a line's onset on twin variant B (config/variants/line_onset_97hz.yaml).

Run after `snakemake --cores 2 --configfile config/variants/line_onset_97hz.yaml`; prints,
per line minute, the ms from the onset (25 s) until each controller's 50 ms sliding RMS is
at or below the traditional PID's and stays there for 1 s (inf: never). Output kept in
recovery_line_onset_97hz.txt.
"""
from predictive_pointing.control.adaptive import recovery_time_ms
from predictive_pointing.results import load_simulation

for sid in ["seg003", "seg007", "seg008"]:
    s = load_simulation(f"results/variant_line_onset_97hz/simulate/{sid}.npz")
    ts = s["ts"]
    onset = int(round(25.0 / ts))
    r = s["residual"]
    out = {c: recovery_time_ms(r[c], r["traditional"], onset, ts, 50.0, 1000.0)
           for c in ["feedforward", "feedforward_adaptive", "linear_adaptive", "supervised", "patchmlp", "linear"]}
    print(sid, {k: round(v, 1) for k, v in out.items()})

"""Print a realism table of this folder as RMS reduction vs the PID (mean over segments), x / y, per readback."""
import sys

import pandas as pd

t = pd.read_csv(sys.argv[1], dtype={"readback": str})
t = t[~t["controller"].isin(["traditional", "persistence"])]
t["cell"] = [f"{x:.1f}" if s == "ok" else "diverged" for x, s in zip(t["reduction_pct"], t["status"])]
p = t.pivot_table(index=["sensing", "mirror_error_pct", "controller"], columns=["readback", "axis"], values="cell",
                  aggfunc="first")
print(p.to_string())

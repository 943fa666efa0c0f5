"""Mean RMS gain per controller with the mirror model right and 10 % off (two workflow runs).

python docs/measurements/variants/mirror_compare.py   (after both variant runs:
config/variants/mirror_nominal.yaml and config/variants/mirror_error_f-10.yaml)
"""
import pandas as pd

runs = {"nominal": "results/variant_mirror_nominal", "f -10 %": "results/variant_mirror_error_f-10"}
g = {k: pd.read_csv(f"{v}/tables/segments.csv").groupby(["controller", "axis"]).g_rms.mean() for k, v in runs.items()}
t = pd.DataFrame(g)
t["loss %"] = 100 * (t["f -10 %"] / t["nominal"] - 1)
print("RMS gain (residual / raw), mean over the 11 test minutes; loss = change with the mirror 10 % slow")
print(t.round(4).to_markdown())

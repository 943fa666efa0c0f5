"""The faults study on a twin's trained results, with the adaptive controllers and the supervisor.

Run from the repository root after that twin's workflow (results/quick: the quick workflow;
results/variant_bandlimited: snakemake --cores 2 --configfile config/variants/bandlimited.yaml):

    nice -n 10 python docs/measurements/faults/run_study.py quick         # results/quick, config/quick.yaml
    nice -n 10 python docs/measurements/faults/run_study.py bandlimited   # results/variant_bandlimited

Writes docs/measurements/faults/<variant>/faults.csv, faults_summary.csv, faults.png and prints
the summary. faults.controllers: feedforward, feedforward_adaptive, linear_adaptive, supervised,
lqg beside the PIDs the study always runs (traditional, one predictive PID per forecaster, oracle);
2 test segments x their first 3 s; the default faults.inject set and actuator limits.
"""
import logging
import sys
import time
from pathlib import Path

import pandas as pd

from predictive_pointing.config import load_config
from predictive_pointing.stages.faults import main

VARIANTS = {"quick": ("config/quick.yaml", "results/quick"),
            "bandlimited": ("config/variants/bandlimited.yaml", "results/variant_bandlimited")}
CONTROLLERS = ["feedforward", "feedforward_adaptive", "linear_adaptive", "supervised", "lqg"]

logging.basicConfig(level=logging.INFO)
variant = sys.argv[1] if len(sys.argv) > 1 else "quick"
config, results = VARIANTS[variant]
out = Path(__file__).parent / variant
out.mkdir(exist_ok=True)
cfg = load_config(config)
cfg["faults"]["segments"] = 2
cfg["faults"]["duration_s"] = 3.0
cfg["faults"]["controllers"] = CONTROLLERS
t0 = time.process_time()
paths = main(cfg, f"{results}/data/index.csv", f"{results}/control", f"{results}/models",
             out / "faults.csv", out / "faults.png", out / "faults_summary.csv")
print(f"{variant}: {time.process_time() - t0:.0f} s CPU")
pd.set_option("display.width", 250)
pd.set_option("display.max_columns", 30)
pd.set_option("display.max_rows", 200)
print(pd.read_csv(paths["summary"]).round(3).to_string())

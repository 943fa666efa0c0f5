"""The faults study on the quick twin's trained results (results/quick), every configured controller.

Run from the repository root after the quick workflow:  python docs/measurements/faults/run_study.py
Writes docs/measurements/faults/faults.csv, faults_summary.csv, faults.png and prints the summary.
"""
import logging
import sys
from pathlib import Path

import pandas as pd

from predictive_pointing.config import load_config
from predictive_pointing.stages.faults import main

logging.basicConfig(level=logging.INFO)
out = Path(__file__).parent
cfg = load_config("config/quick.yaml")
cfg["faults"]["segments"] = int(sys.argv[1]) if len(sys.argv) > 1 else 2
cfg["faults"]["controllers"] = None  # feedforward, feedforward_adaptive, linear_adaptive, supervised
paths = main(cfg, "results/quick/data/index.csv", "results/quick/control", "results/quick/models",
             out / "faults.csv", out / "faults.png", out / "faults_summary.csv")
pd.set_option("display.width", 250)
pd.set_option("display.max_columns", 30)
pd.set_option("display.max_rows", 200)
print(pd.read_csv(paths["summary"]).round(3).to_string())

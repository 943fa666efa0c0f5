"""The `predictive-pointing sweep` subcommands (point, summary) through the CLI."""

import json

import pandas as pd

from predictive_pointing import cli
from predictive_pointing.io import write_csv, write_json
from predictive_pointing.sweep.points import DELAY_KEY, FREQ_KEY


def _points(root):
    dirs = []
    for d in (0.3, 0.9):
        for f in (100, 400):
            name = f"{DELAY_KEY}~{d}_{FREQ_KEY}~{f}"
            folder = root / name
            write_json(folder / "point.json", {"point": name, "params": {DELAY_KEY: d, FREQ_KEY: f}})
            rows = [dict(predictor=c, axis=a, metric=m, reduction_pct=(d - 0.5) * 50, std_pct=1.0, sem_pct=0.5,
                         gain_baseline_mean=0.5, gain_predictor_mean=0.5 - (d - 0.5) / 4, n_segments=2)
                    for c in ("linear", "feedforward") for a in "xy" for m in ("rms", "p2v", "fwhm")]
            write_csv(folder / "tables" / "reductions.csv", pd.DataFrame(rows))
            dirs.append(str(folder))
    return dirs


def test_summary_subcommand(tmp_path):
    dirs = _points(tmp_path / "sweep")
    cfg = json.dumps({"sweep": {"metric": "p2v"}})
    out = tmp_path / "sweep" / "summary.csv"
    rc = cli.main(["sweep", "summary", "--config", cfg, "--out", str(out), "--figures-dir",
                   str(tmp_path / "sweep" / "figures"), *dirs])
    assert rc == 0
    table = pd.read_csv(out)
    assert len(table) == 4 * 2 * 2 * 3 and set(table["controller"]) == {"linear", "feedforward"}
    for c in ("linear", "feedforward"):
        assert (tmp_path / "sweep" / "figures" / f"heatmap_{c}.png").stat().st_size > 1000


def test_point_subcommand_refuses_bad_params(tmp_path, capsys):
    rc = cli.main(["sweep", "point", "--config", "{}", "--index", "i.csv", "--forecasts-dir", "f", "--control-dir",
                   "c", "--models-dir", "m", "--out-dir", "o", "--point", "p~1", "--params", "{not json"])
    assert rc == 2 and "--params: not valid JSON" in capsys.readouterr().err

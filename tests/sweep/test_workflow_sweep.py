"""The sweep through Snakemake, in a scratch copy of the workflow, on a tiny synthetic twin.

Checks what the README promises: every point gets its own folder, tuned for its timing and
mirror; a point with another horizon trains and forecasts once for that horizon; a second
dry run has nothing to do; changing one row of the table reruns that point only.
"""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from tiny_sweep import TINY

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

ROWS = [(0.3, 150, 5), (0.3, 300, 5), (0.6, 150, 5), (0.6, 300, 5), (0.9, 300, 7), (1.2, 300, 7)]
HEADER = "control.delay_ms\tcontrol.mirror.f_hz\tmodel.horizon\n"


def _table(rows):
    return HEADER + "".join(f"{d}\t{f}\t{h}\n" for d, f, h in rows)


def _snakemake(workdir, *args):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    # targets first: --configfile takes every following word that is not an option
    proc = subprocess.run([sys.executable, "-m", "snakemake", *args, "--cores", "2", "--configfile", "config/tiny.yaml"],
                          cwd=workdir, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return proc


def _planned(proc) -> dict[str, int]:
    """{rule: count} of the 'Job stats' table (empty when there is nothing to do)."""
    text = proc.stdout + proc.stderr
    if "Nothing to be done" in text:
        return {}
    stats = text.split("Job stats:")[1].split("total")[0]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)\s*$", stats, re.M) if m.group(1) != "job"}


def _finished(proc) -> dict[str, int]:
    """{rule: count} of the jobs a run finished (its "Finished jobid: N (Rule: name)" lines)."""
    counts = {}
    for m in re.finditer(r"Finished jobid: \d+ \(Rule: (\w+)\)", proc.stdout + proc.stderr):
        counts[m.group(1)] = counts.get(m.group(1), 0) + 1
    return counts


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    work = tmp_path_factory.mktemp("sweepwf")
    for item in ("Snakefile", "workflow", "config"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, work / item)
    (work / "config" / "tiny.yaml").write_text(TINY)
    (work / "config" / "sweep_test.tsv").write_text(_table(ROWS))
    first = _finished(_snakemake(work, "sweep"))
    return work, first


def _name(d, f, h):
    return f"control.delay_ms~{d}_control.mirror.f_hz~{f}_model.horizon~{h}"


def test_one_folder_per_point_tuned_for_it(workdir):
    work, _ = workdir
    sweep = work / "results" / "tiny" / "sweep"
    for d, f, h in ROWS:
        pid = json.loads((sweep / _name(d, f, h) / "control" / "pid.json").read_text())
        assert pid["timing"]["delay_ms"] == d and pid["mirror"]["f_hz"] == f and pid["timing"]["horizon"] == h
    table = pd.read_csv(sweep / "summary.csv")
    assert len(table) == len(ROWS) * 4 * 2 * 3
    assert set(table["controller"]) == {"persistence", "linear", "oracle", "feedforward"}
    assert (table["n_segments"] == 2).all()
    for c in ("persistence", "linear", "oracle", "feedforward"):
        assert (sweep / "figures" / f"heatmap_{c}.png").stat().st_size > 1000


def test_models_and_forecasts_once_per_horizon(workdir):
    work, first = workdir
    res = work / "results" / "tiny"
    assert first["train_linear"] == 1 and first["sweep_train_linear"] == 1  # horizon 5 shared with `all`, 7 its own
    assert first["sweep_forecast"] == 2 * 2  # two test segments x two horizons, not per point
    assert first["sweep_tune"] == first["sweep_point"] == len(ROWS)
    assert (res / "models" / "linear.npz").is_file() and (res / "sweep" / "models" / "horizon~7" / "linear.npz").is_file()
    assert not (res / "simulate").exists()  # the sweep does not run the per-segment simulate jobs of `all`


def test_second_dry_run_has_nothing_to_do(workdir):
    work, _ = workdir
    assert _planned(_snakemake(work, "sweep", "-n")) == {}


def test_changed_row_reruns_that_point_only(workdir):
    work, _ = workdir
    table = work / "config" / "sweep_test.tsv"
    rows = list(ROWS)
    rows[3] = (0.6, 250, 5)
    table.write_text(_table(rows))
    try:
        planned = _planned(_snakemake(work, "sweep", "-n"))
    finally:
        table.write_text(_table(ROWS))
    assert planned == {"sweep_tune": 1, "sweep_point": 1, "sweep_summary": 1, "sweep": 1}

"""End to end: the quick config through Snakemake, in a scratch copy of the workflow.

Also checks what the README promises: a second dry run has nothing to do, a changed config
value reruns only the stages that depend on it, and the HTML report builds.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def _snakemake(workdir, *args, check=True):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "--cores", "2", "--configfile", "config/quick.yaml", *args],
        cwd=workdir, env=env, capture_output=True, text=True,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return proc


def _planned_rules(proc) -> set[str]:
    """Rule names of the 'Job stats' table of a dry run."""
    text = proc.stdout + proc.stderr
    if "Nothing to be done" in text:
        return set()
    stats = text.split("Job stats:")[1].split("total")[0]
    return {m.group(1) for m in re.finditer(r"^(\w+)\s+\d+\s*$", stats, re.M)} - {"job"}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    work = tmp_path_factory.mktemp("wf")
    for item in ("Snakefile", "workflow", "config"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, work / item)
    _snakemake(work)
    return work


def test_quick_workflow_outputs(workdir):
    res = workdir / "results" / "quick"
    for rel in [
        "data/index.csv", "data/summary.csv", "data/summary_psd.png",
        "models/patchmlp.pt", "models/patchmlp_history.json", "models/loss_curve.png", "models/linear.npz",
        "tables/validation_mse.csv", "control/pid.json", "tables/segments.csv", "tables/reductions.csv",
        "tables/reductions.md", "diagnostics/failures.csv",
    ]:
        assert (res / rel).is_file() and (res / rel).stat().st_size > 0, rel
    pngs = sorted((res / "figures").glob("*.png"))
    assert len(pngs) >= 13 and all(p.stat().st_size > 1000 for p in pngs)
    rrds = sorted((res / "recordings").glob("*.rrd"))
    assert rrds, "no recordings"
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    for rrd in rrds:
        assert rrd.stat().st_size < 100e6
        proc = subprocess.run([rerun, "rrd", "verify", str(rrd)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


def test_line_found_exactly_in_the_segments_that_carry_it(workdir):
    import pandas as pd

    res = workdir / "results" / "quick"
    fails = pd.read_csv(res / "diagnostics" / "failures.csv", dtype={"novel_peaks_hz": str})
    truth = fails["novel_line_hz_truth"].notna()
    found = fails["novel_peaks_hz"].fillna("").map(
        lambda s: any(abs(float(f) - 67.7) < 1.0 for f in s.split(";") if f))
    assert truth.any() and (found == truth).all()


def test_bench_times_simulation_of_the_run(workdir):
    from predictive_pointing.stages.bench import main

    out = main(str(workdir / "config" / "quick.yaml"), str(workdir / "bench"), quick=True, repeats=1,
               sections=("controller",), simulation_of=str(workdir / "results" / "quick"))
    assert out["simulation"]["n_segments"] == 5 and out["simulation"]["total_s"] > 0


def test_second_dry_run_has_nothing_to_do(workdir):
    assert _planned_rules(_snakemake(workdir, "-n")) == set()


def _planned_counts(proc) -> dict[str, int]:
    """Rule name -> job count of the 'Job stats' table of a dry run."""
    text = proc.stdout + proc.stderr
    if "Nothing to be done" in text:
        return {}
    stats = text.split("Job stats:")[1].split("total")[0]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)\s*$", stats, re.M)}


def test_segments_are_simulated_in_batches(workdir):
    """quick.yaml: 6 segments, workflow.segments_per_job 2 -> three batch manifests, every per-segment file."""
    res = workdir / "results" / "quick"
    manifests = sorted((res / "simulate" / "batches").glob("*.json"))
    assert [m.stem for m in manifests] == ["000", "001", "002"]
    import pandas as pd

    ids = list(pd.read_csv(res / "data" / "index.csv", dtype={"segment_id": str})["segment_id"])
    for seg in ids:
        for rel in (f"forecasts/{seg}.npz", f"simulate/{seg}.npz", f"simulate/{seg}.csv", f"simulate/events/{seg}.csv"):
            assert (res / rel).is_file(), rel


def test_one_changed_segment_reruns_its_batch_only(workdir):
    seg = workdir / "results" / "quick" / "data" / "segments" / "seg003.npz"
    st = seg.stat()
    try:
        os.utime(seg, (st.st_atime + 3600, st.st_mtime + 3600))
        planned = _planned_counts(_snakemake(workdir, "-n"))
    finally:
        os.utime(seg, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert planned.get("simulate") == 1
    assert not set(planned) & {"prepare", "train_patchmlp", "train_linear", "tune", "realism"}
    assert _planned_rules(_snakemake(workdir, "-n")) == set()


def test_changed_value_reruns_only_dependent_stages(workdir):
    quick = workdir / "config" / "quick.yaml"
    original = quick.read_text()
    cfg = yaml.safe_load(original)
    cfg["diagnostics"]["excess_db"] = 12.0
    try:
        quick.write_text(yaml.safe_dump(cfg))
        planned = _planned_rules(_snakemake(workdir, "-n"))
    finally:
        quick.write_text(original)
    assert "evaluate" in planned
    assert not planned & {"prepare", "train_patchmlp", "train_linear", "forecast", "tune", "simulate"}


def test_report_builds(workdir):
    _snakemake(workdir, "--report", "report.html")
    html = (workdir / "report.html").read_text(errors="replace")
    assert len(html) > 10_000 and "reductions" in html


def test_adding_the_retrained_predictor_plans_its_checkpoint_and_every_segment(workdir):
    """Existing segment results must not be kept when patchmlp_retrained joins the predictors."""
    planned = _planned_rules(_snakemake(
        workdir, "-n", "--config", 'predictors=["persistence","linear","patchmlp","patchmlp_retrained"]'))
    assert {"retrain_plan", "simulate", "evaluate"} <= planned
    assert not planned & {"prepare", "train_patchmlp", "train_linear", "tune"}


@pytest.mark.parametrize("key, value", [("actuator.enabled", True), ("bound.order", 256)])
def test_every_section_a_simulate_job_reads_reaches_it(workdir, key, value):
    """A section the simulate stage reads but its rule does not pass would be filled from the
    schema's defaults in the job: the setting silently ignored. Changing it must plan the batches."""
    quick = workdir / "config" / "quick.yaml"
    original = quick.read_text()
    cfg = yaml.safe_load(original)
    section, name = key.split(".")
    cfg.setdefault(section, {})[name] = value
    try:
        quick.write_text(yaml.safe_dump(cfg))
        planned = _planned_rules(_snakemake(workdir, "-n"))
    finally:
        quick.write_text(original)
    assert "simulate" in planned

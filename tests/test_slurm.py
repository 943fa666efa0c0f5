"""A tiny sweep through the Snakemake SLURM executor on a real single-node SLURM.

Starts the cluster of scripts/slurm/start_local_cluster.sh (slurmctld + slurmd + munged on
this machine, in a scratch folder), runs the same two-point sweep locally and through
workflow/profiles/slurm, checks that the summaries are equal and that the jobs really went
through SLURM, and stops the cluster. Opt-in: ``pytest -m slurm`` (root, Debian's
slurm-wlm and munge, and the [cluster] extra).
"""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from tiny_sweep import TINY

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slurm

TABLE = "control.delay_ms\tcontrol.mirror.f_hz\n0.3\t150\n0.9\t300\n"
SLURM_ARGS = ["--profile", "workflow/profiles/slurm", "--jobs", "4", "--slurm-status-command", "squeue",
              "--slurm-no-account", "--slurm-init-seconds-before-status-checks", "2"]


def _missing() -> str | None:
    """Why this machine cannot run the test, or None."""
    for tool in ("slurmctld", "slurmd", "sbatch", "squeue", "munged"):
        if shutil.which(tool) is None:
            return f"{tool} not found: apt-get update && apt-get install -y slurm-wlm munge"
    if os.geteuid() != 0:
        return "starting slurmctld/slurmd needs root"
    try:
        import snakemake_executor_plugin_slurm  # noqa: F401
    except ImportError:
        return "snakemake-executor-plugin-slurm not installed: pip install -e '.[cluster]'"
    return None


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    why = _missing()
    if why:
        pytest.skip(why)
    state = tmp_path_factory.mktemp("slurm")
    env = dict(os.environ, PP_SLURM_DIR=str(state))
    start = subprocess.run(["bash", str(ROOT / "scripts" / "slurm" / "start_local_cluster.sh")], env=env,
                           capture_output=True, text=True, timeout=120)
    try:
        assert start.returncode == 0, f"cluster did not start:\n{start.stdout}\n{start.stderr}"
        yield env
    finally:
        subprocess.run(["bash", str(ROOT / "scripts" / "slurm" / "stop_local_cluster.sh")], env=env,
                       capture_output=True, text=True, timeout=120)


def _workdir(root: Path) -> Path:
    root.mkdir()
    for item in ("Snakefile", "workflow", "config"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, root / item)
    (root / "config" / "tiny.yaml").write_text(TINY)
    (root / "config" / "sweep_test.tsv").write_text(TABLE)
    return root


def _snakemake(workdir, env, *args):
    env = dict(env, PATH=f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "snakemake", "sweep", "--configfile", "config/tiny.yaml", *args],
                          cwd=workdir, env=env, capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}")
    return proc, wall


def test_sweep_through_slurm_equals_local(cluster, tmp_path):
    local, t_local = _snakemake(_workdir(tmp_path / "local"), os.environ, "--cores", "2")
    slurm, t_slurm = _snakemake(_workdir(tmp_path / "slurm"), cluster, *SLURM_ARGS)
    text = slurm.stdout + slurm.stderr
    assert "SLURM jobid" in text, text[-3000:]
    print(f"local sweep {t_local:.1f} s, SLURM sweep {t_slurm:.1f} s")
    a = pd.read_csv(tmp_path / "local" / "results" / "tiny" / "sweep" / "summary.csv")
    b = pd.read_csv(tmp_path / "slurm" / "results" / "tiny" / "sweep" / "summary.csv")
    assert len(a) == 2 * 4 * 2 * 3
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-9, atol=1e-12)
    # a second run through SLURM has nothing to do
    again, _ = _snakemake(tmp_path / "slurm", cluster, *SLURM_ARGS, "-n")
    assert "Nothing to be done" in again.stdout + again.stderr

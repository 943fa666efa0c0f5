import subprocess
import sys

import pytest

from predictive_pointing.cli import STAGES, build_parser, main, subcommand

CONTRACT = ["fetch", "prepare", "train", "simulate", "evaluate", "figures", "record", "bench"]


def test_every_contract_stage_is_a_subcommand():
    sub = next(a for a in build_parser()._actions if a.dest == "stage")
    assert set(CONTRACT) <= set(sub.choices)
    assert set(sub.choices) == {subcommand(s) for s in STAGES}


@pytest.mark.parametrize("stage", [subcommand(s) for s in STAGES])
def test_each_stage_has_help(stage):
    proc = subprocess.run(
        [sys.executable, "-m", "predictive_pointing.cli", stage, "--help"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "usage: predictive-pointing" in proc.stdout and stage in proc.stdout


def test_domain_error_is_one_line_and_exit_2(tmp_path, capsys):
    code = main(["summary", "--index", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "s.csv"),
                 "--psd", str(tmp_path / "p.png")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "missing.csv" in err
    assert not (tmp_path / "s.csv").exists()

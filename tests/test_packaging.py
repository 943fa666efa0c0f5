"""Packaging: a wheel installed non-editably (as ``pip install .`` or a cluster image does)
runs the stages that read their config, with no source tree to fall back on.

The wheel is built from a scratch copy of the repository (so no ``build/`` is left in the
work tree) and installed with ``--no-deps`` into a fresh virtual environment outside the
repository; that environment sees this one's site-packages through a ``.pth`` file, so
torch and the other dependencies are not downloaded again. ``.pth`` lines only add
folders, they do not run the editable install's own ``.pth`` hook, so the package can
only come from the wheel (checked).
"""

import json
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]

#: what a clone holds that the build needs (resources/*.yaml link into workflow/ and config/)
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "src", "workflow", "config")


def _run(cmd, cwd, timeout=300):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """``(venv python, venv bin folder, scratch folder)`` with the wheel installed."""
    tmp = tmp_path_factory.mktemp("pkg")
    src = tmp / "src-copy"
    src.mkdir()
    for item in SOURCES:
        path = ROOT / item
        if path.is_dir():
            shutil.copytree(path, src / item, symlinks=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
        elif path.exists():
            shutil.copy2(path, src / item)
    dist = tmp / "dist"
    no_iso = ["--no-build-isolation"] if _has_setuptools() else []  # else pip fetches setuptools itself
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", *no_iso, "-w", dist, src], cwd=tmp)
    wheels = list(dist.glob("predictive_pointing-*.whl"))
    assert len(wheels) == 1
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp)
    py = venv / "bin" / "python"
    purelib = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp).stdout.strip())
    (purelib / "outer_env.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--ignore-installed", wheels[0]], cwd=tmp)
    return py, venv / "bin", tmp


def _has_setuptools() -> bool:
    try:
        import setuptools
    except ImportError:
        return False
    return int(setuptools.__version__.split(".")[0]) >= 68


@pytest.mark.slow
def test_package_comes_from_the_wheel_with_its_data(installed):
    py, _, tmp = installed
    out = _run([py, "-c", "import json, predictive_pointing.config as c; "
                "print(json.dumps([c.__file__, str(c.SCHEMA_PATH), str(c.DEFAULT_CONFIG)]))"], cwd=tmp).stdout
    module, schema, default = (Path(p) for p in json.loads(out))
    assert tmp / "venv" in module.parents and ROOT not in module.parents
    # copies in the wheel, byte for byte the repository's single files
    for packaged, original in ((schema, ROOT / "workflow/schemas/config.schema.yaml"),
                               (default, ROOT / "config/config.yaml"),
                               (default.with_name("quick.yaml"), ROOT / "config/quick.yaml")):
        assert packaged.is_file() and not packaged.is_symlink()
        assert packaged.read_bytes() == original.read_bytes()


@pytest.mark.slow
def test_default_config_loads_without_the_source_tree(installed):
    py, _, tmp = installed
    out = _run([py, "-c", "import json; from predictive_pointing.config import load_config; "
                "print(json.dumps(load_config()))"], cwd=tmp).stdout
    assert json.loads(out) == _repo_default()


def _repo_default() -> dict:
    from predictive_pointing.config import load_config

    return load_config(yaml.safe_load((ROOT / "config" / "config.yaml").read_text()))


@pytest.mark.slow
def test_cli_stages_read_their_config(installed):
    _, bin_dir, tmp = installed
    exe = bin_dir / "predictive-pointing"
    assert "--min-samples" in _run([exe, "prepare", "--help"], cwd=tmp).stdout
    cfg = json.dumps({"data": {"source": "synthetic", "synthetic": {"n_segments": 2, "duration_s": 0.2,
                                                                         "novel_line_segments": [1]}}})
    _run([exe, "prepare", "--config", cfg, "--out", tmp / "out" / "data", "--min-samples", "100"], cwd=tmp)
    index = (tmp / "out" / "data" / "index.csv").read_text().splitlines()
    assert len(index) == 3  # header + 2 segments
    # a bad key is still refused by the packaged schema, in one line naming the key
    proc = subprocess.run([exe, "prepare", "--config", '{"data": {"sourse": "x"}}', "--out", tmp / "bad"],
                          cwd=tmp, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "sourse" in proc.stderr and "Traceback" not in proc.stderr


def test_license_and_citation():
    assert (ROOT / "LICENSE").read_text().startswith("MIT License\n\nCopyright (c) 2026 predictive-pointing contributors")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["license"] == "MIT"
    paper = cff["preferred-citation"]
    assert paper["title"].startswith("Patch-MLP-Based Predictive Control")
    assert paper["authors"][0]["family-names"] == "Wang" and len(paper["authors"]) == 11
    assert [r["doi"] for r in cff["references"]] == ["10.14278/rodare.4034", "10.14278/rodare.4036"]
    assert all(r["url"].startswith("https://rodare.hzdr.de/record/") for r in cff["references"])
    tex = ROOT.parent / "shared" / "paper" / "000_4e35663e38265506.txt"
    if tex.is_file():  # the same title as the paper's source
        assert "\\title{" + paper["title"] + "}" in tex.read_text()

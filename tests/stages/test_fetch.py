"""The ``fetch`` stage: parser, config handling and a fetch from a local fake RODARE."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from predictive_pointing.errors import ConfigError
from predictive_pointing.stages import fetch

DATA = b"t,x,y\n0,1,2\n"


@pytest.fixture
def rodare():
    """A fake Invenio site on 127.0.0.1: ``rodare(record, files)`` serves ``files`` (name -> bytes)
    as record ``record`` and returns ``(url, hits)``, ``hits[name]`` counting that file's downloads."""
    records: dict = {}
    hits: dict = {}

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802
            base = f"http://127.0.0.1:{self.server.server_address[1]}"
            parts = self.path.strip("/").split("/")
            if parts[:2] == ["api", "records"] and len(parts) == 3 and parts[2] in records:
                rec = parts[2]
                body = json.dumps({"files": [
                    {"key": k, "size": len(v), "checksum": "md5:" + hashlib.md5(v).hexdigest(),
                     "links": {"self": f"{base}/files/{rec}/{k}"}} for k, v in records[rec].items()]}).encode()
                ctype = "application/json"
            elif parts[0] == "files" and len(parts) == 3 and parts[2] in records.get(parts[1], {}):
                hits[parts[2]] = hits.get(parts[2], 0) + 1
                body, ctype = records[parts[1]][parts[2]], "text/csv"
            else:
                self.send_error(404)
                return
            self.send_response(200)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()

    def serve(record: int, files: dict) -> tuple[str, dict]:
        records[str(record)] = dict(files)
        return f"http://127.0.0.1:{server.server_address[1]}", hits

    yield serve
    server.shutdown()
    server.server_close()
    thread.join(timeout=5)


def _parser():
    parser = argparse.ArgumentParser(prog="predictive-pointing")
    fetch.add_parser(parser.add_subparsers(dest="stage"))
    return parser


def test_parser_registers_fetch_with_help():
    parser = _parser()
    args = parser.parse_args(["fetch", "--dest", "raw", "--no-progress"])
    assert args.func is fetch.run and args.dest == "raw" and args.no_progress and args.config
    sub = parser._subparsers._group_actions[0].choices["fetch"]
    text = sub.format_help()
    assert "--dest DIR" in text and "--no-progress" in text and "--config" in text and "md5" in text
    with pytest.raises(SystemExit):
        parser.parse_args(["fetch"])  # --dest is required


def test_main_fetches_the_configured_record(rodare, tmp_path):
    url, hits = rodare(7, {"m1.csv": DATA})
    cfg = {"data": {"rodare": {"url": url, "record": 7, "timeout_s": 5, "retries": 2}}}
    paths = fetch.main(cfg, tmp_path / "raw", progress=False)
    assert paths == [tmp_path / "raw" / "m1.csv"]
    assert paths[0].read_bytes() == DATA
    assert json.loads((tmp_path / "raw" / "manifest.json").read_text())["record"] == 7
    fetch.main(cfg, tmp_path / "raw", progress=False)
    assert hits == {"m1.csv": 1}  # second run resumes


def test_run_with_inline_json_config(rodare, tmp_path, capsys):
    url, _ = rodare(7, {"m1.csv": DATA})
    cfg = json.dumps({"data": {"source": "rodare", "rodare": {"url": url, "record": 7, "timeout_s": 5}}})
    args = _parser().parse_args(["fetch", "--config", cfg, "--dest", str(tmp_path / "raw"), "--no-progress"])
    assert args.func(args) == 0
    assert "1 data file" in capsys.readouterr().out
    assert (tmp_path / "raw" / "m1.csv").read_bytes() == DATA


def test_main_without_rodare_section_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="data.rodare"):
        fetch.main({"data": {}}, tmp_path)
    with pytest.raises(ConfigError, match="record"):
        fetch.main({"data": {"rodare": {"url": "http://127.0.0.1:9"}}}, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_module_imports_no_heavy_libraries():
    code = ("import sys, predictive_pointing.stages.fetch; "
            "print(sorted(m for m in ('torch', 'matplotlib', 'requests', 'pandas', 'rerun') if m in sys.modules))")
    env = {**os.environ, "PYTHONPATH": str(Path(fetch.__file__).parents[2])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert out.stdout.strip() == "[]"


# ------------------------------------------------------------ the workflow's fetch -> prepare
ROOT = Path(__file__).resolve().parents[2]


def _recording(n: int, phase: float) -> bytes:
    lines = ["t,x,y"] + [f"{k * 1e-3:.6f},{(k * 7 + phase) % 5:.3f},{(k * 3 + phase) % 11:.3f}" for k in range(n)]
    return ("\n".join(lines) + "\n").encode()


def _workflow(tmp_path, data: dict) -> Path:
    """A scratch copy of the workflow with a config file ``rodare.yaml`` holding ``data``."""
    import shutil

    import yaml

    work = tmp_path / "wf"
    work.mkdir()
    for item in ("Snakefile", "workflow", "config"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, work / item)
    cfg = {"data": data, "model": {"window": 100, "patch": 10, "horizon": 5}}
    (work / "rodare.yaml").write_text(yaml.safe_dump(cfg))
    return work


def _snakemake(work: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    return subprocess.run([sys.executable, "-m", "snakemake", *args, "--cores", "1", "--configfile", "rodare.yaml"],
                          cwd=work, env=env, capture_output=True, text=True, timeout=300)


def test_workflow_fetches_into_data_path_dry_run(tmp_path):
    # data.path is rodare's download folder: fetch must write there, prepare read there
    work = _workflow(tmp_path, {"source": "rodare", "path": "downloads/phelix"})
    proc = _snakemake(work, "-n", "results/rodare/data/index.csv")
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text[-3000:]
    assert "MissingInputException" not in text
    assert "output: downloads/phelix/manifest.json" in text
    assert "input: downloads/phelix/manifest.json" in text  # prepare reads what fetch wrote
    # without data.path: results/<name>/raw, as before
    (work / "rodare.yaml").write_text(json.dumps({"data": {"source": "rodare", "name": "phx"}}))
    proc = _snakemake(work, "-n", "results/phx/data/index.csv")
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    assert "output: results/phx/raw/manifest.json" in proc.stdout + proc.stderr


@pytest.mark.slow
def test_workflow_fetch_then_prepare_from_data_path(rodare, tmp_path):
    url, hits = rodare(9, {"m1.csv": _recording(300, 0.0), "m2.csv": _recording(300, 1.0)})
    work = _workflow(tmp_path, {"source": "rodare", "path": "downloads/phelix",
                                "rodare": {"url": url, "record": 9, "timeout_s": 5, "retries": 1}})
    proc = _snakemake(work, "results/rodare/data/index.csv")
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    assert sorted(p.name for p in (work / "downloads" / "phelix").iterdir()) == ["m1.csv", "m2.csv", "manifest.json"]
    assert hits == {"m1.csv": 1, "m2.csv": 1}  # each file downloaded once
    assert not (work / "results" / "rodare" / "raw").exists()
    import pandas as pd

    index = pd.read_csv(work / "results" / "rodare" / "data" / "index.csv")
    assert sorted(index["segment_id"]) == ["m1", "m2"] and (index["n_samples"] == 300).all()

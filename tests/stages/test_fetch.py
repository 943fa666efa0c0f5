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
def site():
    """A fake Invenio record 7 with one file, on 127.0.0.1; counts file requests."""
    hits = {"file": 0}

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802
            base = f"http://127.0.0.1:{self.server.server_address[1]}"
            if self.path == "/api/records/7":
                body, ctype = json.dumps({"files": [{
                    "key": "m1.csv", "size": len(DATA), "checksum": "md5:" + hashlib.md5(DATA).hexdigest(),
                    "links": {"self": base + "/files/m1.csv"}}]}).encode(), "application/json"
            elif self.path == "/files/m1.csv":
                hits["file"] += 1
                body, ctype = DATA, "text/csv"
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
    yield f"http://127.0.0.1:{server.server_address[1]}", hits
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


def test_main_fetches_the_configured_record(site, tmp_path):
    url, hits = site
    cfg = {"data": {"rodare": {"url": url, "record": 7, "timeout_s": 5, "retries": 2}}}
    paths = fetch.main(cfg, tmp_path / "raw", progress=False)
    assert paths == [tmp_path / "raw" / "m1.csv"]
    assert paths[0].read_bytes() == DATA
    assert json.loads((tmp_path / "raw" / "manifest.json").read_text())["record"] == 7
    fetch.main(cfg, tmp_path / "raw", progress=False)
    assert hits["file"] == 1  # second run resumes


def test_run_with_inline_json_config(site, tmp_path, capsys):
    url, _ = site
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

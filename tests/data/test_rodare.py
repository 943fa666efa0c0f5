"""RODARE fetcher against a real HTTP server on 127.0.0.1 serving a fake Invenio record."""

from __future__ import annotations

import hashlib
import io
import json
import os
import tarfile
import threading
import zipfile
from collections import Counter
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from predictive_pointing.data import rodare
from predictive_pointing.errors import ChecksumError, FetchError

from schema_defaults import assert_signature_defaults  # noqa: E402 (tests/helpers)

RECORD = 4034
FAST = dict(timeout=5, retries=3, backoff_s=0.01, progress=False)


class FakeRodare:
    """Routes of a fake Invenio site; counts requests per path."""

    def __init__(self):
        self.routes: dict[str, dict] = {}
        self.counts: Counter = Counter()
        self.lock = threading.Lock()
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802
                with fake.lock:
                    fake.counts[self.path] += 1
                    route = fake.routes.get(self.path)
                    fail = route["fail"].pop(0) if route and route["fail"] else None
                if route is None:
                    self.send_error(404, "Not Found")
                    return
                body = route["body"]
                if isinstance(fail, int):
                    self.send_error(fail)
                    return
                self.send_response(200)
                self.send_header("Content-Type", route["ctype"])
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                if fail == "drop" or route["drop_always"]:
                    self.wfile.write(body[: len(body) // 2])
                    self.wfile.flush()
                    self.close_connection = True
                    return
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self.thread.start()

    def route(self, path, body: bytes, ctype="application/octet-stream", fail=(), drop_always=False):
        self.routes[path] = {"body": body, "ctype": ctype, "fail": list(fail), "drop_always": drop_always}

    def record(self, files: dict[str, bytes], *, record=RECORD, old=False, md5=None, **file_opts):
        """Serve ``files`` (key -> bytes) and the record JSON listing them."""
        entries = []
        for key, data in files.items():
            path = f"/api/files/bucket/{key}"
            self.route(path, data, **file_opts.get(key, {}))
            digest = (md5 or {}).get(key, hashlib.md5(data).hexdigest())
            if old:
                entries.append({"filename": key, "filesize": len(data), "checksum": digest,
                                "links": {"download": self.url + path}})
            else:
                entries.append({"key": key, "size": len(data), "checksum": f"md5:{digest}",
                                "links": {"self": self.url + path}})
        self.route(f"/api/records/{record}", json.dumps({"id": record, "files": entries}).encode(), "application/json")

    def file_count(self, key):
        return self.counts[f"/api/files/bucket/{key}"]

    def close(self):
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=5)


@pytest.fixture
def site():
    fake = FakeRodare()
    yield fake
    fake.close()


def _tree(folder):
    """Every path under ``folder``, relative, hidden (temporary) ones included."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")) if folder.exists() else []


A = b"t,x,y\n0,1,2\n0.000244,1.5,2.5\n"
B = bytes(range(256)) * 40


def test_happy_path_downloads_verifies_and_writes_manifest(site, tmp_path):
    site.record({"a.csv": A, "b.bin": B})
    dest = tmp_path / "raw"
    paths = rodare.fetch_record(site.url, RECORD, dest, **FAST)
    assert paths == [dest / "a.csv", dest / "b.bin"]
    assert (dest / "a.csv").read_bytes() == A and (dest / "b.bin").read_bytes() == B
    assert _tree(dest) == ["a.csv", "b.bin", "manifest.json"]  # no temporary files left
    man = json.loads((dest / "manifest.json").read_text())
    assert man["record"] == RECORD and man["base_url"] == site.url
    assert [(f["key"], f["size"], f["md5"]) for f in man["files"]] == [
        ("a.csv", len(A), hashlib.md5(A).hexdigest()),
        ("b.bin", len(B), hashlib.md5(B).hexdigest()),
    ]


def test_record_files_parses_new_form(site):
    site.record({"a.csv": A})
    (f,) = rodare.record_files(site.url, RECORD, timeout=5)
    assert f == rodare.RemoteFile("a.csv", len(A), hashlib.md5(A).hexdigest(), site.url + "/api/files/bucket/a.csv")


def test_old_filename_filesize_form(site, tmp_path):
    site.record({"a.csv": A}, old=True)
    (f,) = rodare.record_files(site.url, RECORD, timeout=5)
    assert (f.key, f.size, f.md5) == ("a.csv", len(A), hashlib.md5(A).hexdigest())
    assert rodare.fetch_record(site.url, RECORD, tmp_path, **FAST) == [tmp_path / "a.csv"]


def test_resume_downloads_nothing_again(site, tmp_path):
    site.record({"a.csv": A, "b.bin": B})
    first = rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    second = rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    assert first == second
    assert site.file_count("a.csv") == 1 and site.file_count("b.bin") == 1


def test_resume_refetches_a_damaged_file(site, tmp_path):
    site.record({"a.csv": A, "b.bin": B})
    rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    (tmp_path / "a.csv").write_bytes(b"damaged")
    rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    assert (tmp_path / "a.csv").read_bytes() == A
    assert site.file_count("a.csv") == 2 and site.file_count("b.bin") == 1


def test_wrong_checksum_raises_and_leaves_nothing(site, tmp_path):
    site.record({"a.csv": A}, md5={"a.csv": "0" * 32})
    dest = tmp_path / "raw"
    with pytest.raises(ChecksumError) as err:
        rodare.fetch_record(site.url, RECORD, dest, **FAST)
    msg = str(err.value)
    assert "a.csv" in msg and "0" * 32 in msg and hashlib.md5(A).hexdigest() in msg
    assert _tree(dest) == []


def test_404_names_the_url_and_is_not_retried(site, tmp_path):
    site.record({"a.csv": A})
    del site.routes["/api/files/bucket/a.csv"]
    with pytest.raises(FetchError) as err:
        rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    assert "404" in str(err.value) and site.url + "/api/files/bucket/a.csv" in str(err.value)
    assert site.file_count("a.csv") == 1
    assert _tree(tmp_path) == []


def test_missing_record_404(site):
    with pytest.raises(FetchError, match=r"404.*|.*404") as err:
        rodare.record_files(site.url, 999, timeout=5)
    assert f"{site.url}/api/records/999" in str(err.value)


def test_connection_dropped_once_is_retried(site, tmp_path):
    site.record({"b.bin": B}, **{"b.bin": {"fail": ["drop"]}})
    assert rodare.fetch_record(site.url, RECORD, tmp_path, **FAST) == [tmp_path / "b.bin"]
    assert (tmp_path / "b.bin").read_bytes() == B
    assert site.file_count("b.bin") == 2


def test_server_errors_are_retried(site, tmp_path):
    site.record({"a.csv": A}, **{"a.csv": {"fail": [503, 429]}})
    rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    assert (tmp_path / "a.csv").read_bytes() == A
    assert site.file_count("a.csv") == 3


def test_connection_always_dropped_gives_up_cleanly(site, tmp_path):
    site.record({"b.bin": B}, **{"b.bin": {"drop_always": True}})
    dest = tmp_path / "raw"
    with pytest.raises(FetchError) as err:
        rodare.fetch_record(site.url, RECORD, dest, **FAST)
    assert "b.bin" in str(err.value) and "3 attempt" in str(err.value)
    assert "\n" not in str(err.value)
    assert site.file_count("b.bin") == 3
    assert _tree(dest) == []


@pytest.mark.parametrize(
    "key", ["../evil.csv", "/tmp/evil.csv", "sub/../../evil.csv", "a\\..\\evil.csv", ".hidden", "we|rd.csv",
            "new\nline.csv", "C:evil.csv", "manifest.json"],
)
def test_unsafe_key_is_refused_and_nothing_written(site, tmp_path, key):
    site.record({key: A})
    dest = tmp_path / "data" / "raw"
    with pytest.raises(FetchError, match="refused"):
        rodare.fetch_record(site.url, RECORD, dest, **FAST)
    assert _tree(tmp_path) == []  # not even dest was created
    assert site.counts["/api/files/bucket/" + key] == 0


def test_key_in_a_subfolder_stays_inside(site, tmp_path):
    site.record({"sub/a.csv": A})
    assert rodare.fetch_record(site.url, RECORD, tmp_path, **FAST) == [tmp_path / "sub" / "a.csv"]


@pytest.mark.parametrize("ctype,body", [("text/html; charset=utf-8", A), ("application/octet-stream", b"\n<!DOCTYPE html><p>login"),
                                        ("application/octet-stream", b"<HTML><body>maintenance")])
def test_html_instead_of_data_is_refused(site, tmp_path, ctype, body):
    site.record({"a.csv": body}, **{"a.csv": {"ctype": ctype}})
    with pytest.raises(FetchError, match="HTML"):
        rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    assert _tree(tmp_path) == []
    assert site.file_count("a.csv") == 1


def test_record_listing_errors(site):
    site.route(f"/api/records/{RECORD}", b"<!DOCTYPE html><html>Record page</html>", "text/html")
    with pytest.raises(FetchError, match="HTML"):
        rodare.record_files(site.url, RECORD, timeout=5)
    site.route(f"/api/records/{RECORD}", b"{not json", "application/json")
    with pytest.raises(FetchError, match="not JSON"):
        rodare.record_files(site.url, RECORD, timeout=5)
    site.route(f"/api/records/{RECORD}", json.dumps({"files": [{"key": "a.csv", "size": 3}]}).encode(), "application/json")
    with pytest.raises(FetchError, match="checksum"):
        rodare.record_files(site.url, RECORD, timeout=5)
    site.route(f"/api/records/{RECORD}", json.dumps({"files": [{"size": 3}]}).encode(), "application/json")
    with pytest.raises(FetchError, match="key"):
        rodare.record_files(site.url, RECORD, timeout=5)
    site.route(f"/api/records/{RECORD}", json.dumps({"metadata": {}}).encode(), "application/json")
    with pytest.raises(FetchError, match="files"):
        rodare.record_files(site.url, RECORD, timeout=5)


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def test_zip_is_extracted_into_its_stem_folder(site, tmp_path):
    site.record({"data.zip": _zip({"seg/m1.csv": A, "m2.csv": B})})
    paths = rodare.fetch_record(site.url, RECORD, tmp_path, **FAST)
    assert paths == [tmp_path / "data" / "m2.csv", tmp_path / "data" / "seg" / "m1.csv"]
    assert paths[1].read_bytes() == A
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert man["files"][0]["extracted_to"] == "data"
    assert rodare.fetch_record(site.url, RECORD, tmp_path, **FAST) == paths  # resume keeps the extraction
    assert site.file_count("data.zip") == 1
    assert not [p for p in _tree(tmp_path) if p.startswith(".")]


def test_zip_with_escaping_member_is_refused(site, tmp_path):
    site.record({"data.zip": _zip({"ok.csv": A, "../evil.csv": A})})
    dest = tmp_path / "raw"
    with pytest.raises(FetchError, match="evil.csv"):
        rodare.fetch_record(site.url, RECORD, dest, **FAST)
    assert not (tmp_path / "evil.csv").exists()
    assert _tree(dest) == ["data.zip"]  # no extraction folder, no temporary folder


def _tar(members: dict[str, bytes], link: str | None = None) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tf:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
        if link:
            info = tarfile.TarInfo(link)
            info.type, info.linkname = tarfile.SYMTYPE, "/etc/passwd"
            tf.addfile(info)
    return buf.getvalue()


def test_tar_gz_is_extracted_and_links_refused(site, tmp_path):
    site.record({"set.tar.gz": _tar({"m1.csv": A})})
    assert rodare.fetch_record(site.url, RECORD, tmp_path / "ok", **FAST) == [tmp_path / "ok" / "set" / "m1.csv"]
    site.record({"set.tar.gz": _tar({"m1.csv": A}, link="passwd")})
    with pytest.raises(FetchError, match="link"):
        rodare.fetch_record(site.url, RECORD, tmp_path / "bad", **FAST)
    assert _tree(tmp_path / "bad") == ["set.tar.gz"]
    site.record({"set.tar": _tar({"/abs.csv": A})})
    with pytest.raises(FetchError, match="abs.csv"):
        rodare.fetch_record(site.url, RECORD, tmp_path / "abs", **FAST)


@pytest.mark.network
@pytest.mark.skipif(os.environ.get("PP_NETWORK_TESTS") != "1", reason="talks to rodare.hzdr.de; set PP_NETWORK_TESTS=1")
def test_real_record_4034_lists_files():
    files = rodare.record_files("https://rodare.hzdr.de", 4034, timeout=60)
    assert files
    assert all(len(f.md5) == 32 and f.url.startswith("https://") for f in files)


def test_timeouts_are_retried_then_reported(tmp_path):
    import socket

    mute = socket.socket()  # accepts connections (backlog) but never answers
    mute.bind(("127.0.0.1", 0))
    mute.listen(8)
    try:
        url = f"http://127.0.0.1:{mute.getsockname()[1]}"
        with pytest.raises(FetchError, match=r"timed out.*2 attempt"):
            rodare.fetch_record(url, RECORD, tmp_path / "raw", timeout=0.2, retries=2, backoff_s=0.01, progress=False)
    finally:
        mute.close()
    assert _tree(tmp_path) == []


def test_large_file_with_progress_bar(site, tmp_path):
    big = os.urandom(rodare.PROGRESS_MIN_BYTES + 12345)
    site.record({"big.bin": big})
    (path,) = rodare.fetch_record(site.url, RECORD, tmp_path, timeout=5, retries=1, progress=True)
    assert path.read_bytes() == big


def test_keyword_defaults_are_the_schemas():
    assert_signature_defaults(rodare.fetch_record, {"timeout": "data.rodare.timeout_s", "retries": "data.rodare.retries"},
                              not_config={"backoff_s", "progress"})
    assert_signature_defaults(rodare.record_files, {"timeout": "data.rodare.timeout_s"}, not_config={"session"})

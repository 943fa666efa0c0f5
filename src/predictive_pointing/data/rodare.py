"""Download a RODARE (Invenio) record: list its files, fetch, verify, extract.

RODARE answers ``GET <site>/api/records/<id>`` with JSON whose ``files`` list holds, per
file, ``key``, ``size``, ``checksum`` (``"md5:<hex>"``) and ``links.self``; older records
say ``filename``/``filesize``/``links.download``. :func:`fetch_record` downloads each file
with ``requests`` (streamed, so an HTML page or a dropped connection is seen early),
retries transient failures with exponential backoff, verifies every md5, writes through
a temporary name, never writes outside the destination folder, and extracts zip/tar
archives into ``dest/<archive stem>/`` after checking every member.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import stat
import tarfile
import tempfile
import time
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path, PurePosixPath
from urllib.parse import urljoin

import requests

from ..config import schema_default
from ..errors import ChecksumError, FetchError
from ..io import atomic_path, write_json

log = logging.getLogger(__name__)

#: characters allowed in one component of a remote file name
_SAFE_PART = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+() -]*$")
_ARCHIVE_SUFFIXES = (".tar.gz", ".tgz", ".tar.bz2", ".tar.xz", ".tar", ".zip")
_CHUNK = 1 << 16
#: files at least this large get a tqdm progress bar
PROGRESS_MIN_BYTES = 1 << 20
MANIFEST = "manifest.json"


@dataclass
class RemoteFile:
    """One file of a record: its name in the record, size in bytes, md5 (hex) and download URL."""

    key: str
    size: int | None
    md5: str
    url: str


class _Transient(FetchError):
    """A failure worth retrying (connection drop, timeout, HTTP 5xx/429)."""


# ---------------------------------------------------------------- listing


def record_files(base_url: str, record, *, timeout: float = schema_default("data.rodare.timeout_s"),
                 session=None) -> list[RemoteFile]:
    """The files of record ``record`` on the Invenio site ``base_url`` (one GET, no retry)."""
    if not re.fullmatch(r"[A-Za-z0-9_-]+", str(record)):
        raise FetchError(f"record id {record!r} is not a plain identifier")
    url = f"{base_url.rstrip('/')}/api/records/{record}"
    sess = session or requests.Session()
    try:
        resp = sess.get(url, timeout=timeout, headers={"Accept": "application/json"})
    except (requests.ConnectionError, requests.Timeout) as exc:
        raise _Transient(f"{url}: request failed ({_short(exc)})") from None
    except requests.RequestException as exc:
        raise FetchError(f"{url}: request failed ({_short(exc)})") from None
    finally:
        if session is None:
            sess.close()
    _check_status(resp, url)
    ctype = resp.headers.get("Content-Type", "")
    if "html" in ctype.lower() or _looks_like_html(resp.content[:512]):
        raise FetchError(f"{url}: got an HTML page, expected the record's JSON (wrong site or record?)")
    try:
        meta = resp.json()
    except ValueError:
        raise FetchError(f"{url}: answer is not JSON (Content-Type {ctype or 'unset'})") from None
    return _parse_files(meta, url, base_url)


def _parse_files(meta, url: str, base_url: str) -> list[RemoteFile]:
    if not isinstance(meta, dict) or "files" not in meta:
        raise FetchError(f"{url}: record JSON has no 'files' list (restricted or empty record?)")
    entries = meta["files"]
    if isinstance(entries, dict):  # InvenioRDM: {"entries": {...} or [...]}
        entries = entries.get("entries", [])
        entries = list(entries.values()) if isinstance(entries, dict) else entries
    if not isinstance(entries, list) or not entries:
        raise FetchError(f"{url}: record lists no files")
    out, seen = [], set()
    for i, e in enumerate(entries):
        if not isinstance(e, dict):
            raise FetchError(f"{url}: files[{i}] is not an object")
        key = e.get("key", e.get("filename"))
        if not isinstance(key, str) or not key:
            raise FetchError(f"{url}: files[{i}] has no 'key' (or 'filename')")
        size = e.get("size", e.get("filesize"))
        if size is not None and (not isinstance(size, int) or size < 0):
            raise FetchError(f"{url}: files[{i}] ({key}): size {size!r} is not a byte count")
        md5 = _parse_md5(e.get("checksum"), f"{url}: files[{i}] ({key})")
        links = e.get("links") or {}
        link = links.get("self") or links.get("download") or links.get("content")
        if not isinstance(link, str) or not link:
            raise FetchError(f"{url}: files[{i}] ({key}) has no 'links.self' (or 'links.download')")
        if key in seen:
            raise FetchError(f"{url}: file key {key!r} appears twice")
        seen.add(key)
        out.append(RemoteFile(key=key, size=size, md5=md5, url=urljoin(base_url.rstrip("/") + "/", link)))
    return out


def _parse_md5(checksum, where: str) -> str:
    if not isinstance(checksum, str) or not checksum:
        raise FetchError(f"{where}: no 'checksum'; refusing an unverifiable file")
    algo, _, digest = checksum.rpartition(":")
    if algo.lower() not in ("", "md5") or not re.fullmatch(r"[0-9a-fA-F]{32}", digest):
        raise FetchError(f"{where}: checksum {checksum!r} is not 'md5:<32 hex digits>'")
    return digest.lower()


# ---------------------------------------------------------------- fetching


def fetch_record(
    base_url: str,
    record,
    dest,
    *,
    timeout: float = schema_default("data.rodare.timeout_s"),
    retries: int = schema_default("data.rodare.retries"),
    backoff_s: float = 1.0,
    progress: bool = True,
) -> list[Path]:
    """Download every file of ``record`` into the folder ``dest``; return the data file paths.

    ``retries`` is the number of attempts per request (1 = no retry; the config's
    ``data.rodare.retries``); waits grow as ``backoff_s * 2**k``. Files already in ``dest``
    with the right md5 are kept. Archives are extracted into ``dest/<stem>/`` and their
    members returned instead of the archive. ``dest/manifest.json`` records what was fetched.
    """
    dest = Path(dest)
    attempts = max(1, int(retries))
    with requests.Session() as sess:
        files = _with_retries(
            lambda: record_files(base_url, record, timeout=timeout, session=sess), attempts, backoff_s
        )
        targets = [(f, _safe_target(dest, f.key)) for f in files]  # refuse any bad name before writing
        dest.mkdir(parents=True, exist_ok=True)
        data_paths: list[Path] = []
        manifest = []
        for f, target in targets:
            fresh = False
            if target.is_file() and _md5(target) == f.md5:
                log.info("%s: present with the right md5, not downloaded again", f.key)
            else:
                _with_retries(lambda: _download(sess, f, target, timeout, progress), attempts, backoff_s)
                fresh = True
            entry = asdict(f) | {"path": target.relative_to(dest).as_posix()}
            if _is_archive(f.key):
                folder = _extract(target, fresh)
                members = sorted(p for p in folder.rglob("*") if p.is_file())
                data_paths += members
                entry["extracted_to"] = folder.relative_to(dest).as_posix()
            else:
                data_paths.append(target)
            manifest.append(entry)
    write_json(dest / MANIFEST, {"record": record, "base_url": base_url, "files": manifest})
    return sorted(data_paths)


def _with_retries(call, attempts: int, backoff_s: float):
    for k in range(attempts):
        try:
            return call()
        except _Transient as exc:
            if k + 1 == attempts:
                raise FetchError(f"{exc} (gave up after {attempts} attempt(s))") from None
            wait = backoff_s * 2**k
            log.warning("%s; retrying in %.2g s (attempt %d of %d)", exc, wait, k + 2, attempts)
            time.sleep(wait)
    raise AssertionError("unreachable")  # pragma: no cover


def _download(sess, f: RemoteFile, target: Path, timeout: float, progress: bool) -> None:
    """One attempt: stream ``f`` to a temporary sibling of ``target``, verify, rename."""
    from tqdm.auto import tqdm

    try:
        with sess.get(f.url, stream=True, timeout=timeout) as resp:
            _check_status(resp, f.url)
            ctype = resp.headers.get("Content-Type", "")
            if "text/html" in ctype.lower():
                raise FetchError(f"{f.url}: got an HTML page (Content-Type {ctype}), expected the data file {f.key}")
            digest, n = hashlib.md5(), 0
            with atomic_path(target) as tmp, open(tmp, "wb") as out, tqdm(
                total=f.size, unit="B", unit_scale=True, desc=f.key, leave=False,
                disable=not progress or (f.size or 0) < PROGRESS_MIN_BYTES,
            ) as bar:
                for chunk in resp.iter_content(_CHUNK):
                    if n == 0 and _looks_like_html(chunk[:512]):
                        raise FetchError(f"{f.url}: got an HTML page, expected the data file {f.key}")
                    out.write(chunk)
                    digest.update(chunk)
                    n += len(chunk)
                    bar.update(len(chunk))
                out.close()
                if f.size is not None and n < f.size:
                    raise _Transient(f"{f.url}: connection ended after {n} of {f.size} bytes")
                got = digest.hexdigest()
                if got != f.md5:
                    raise ChecksumError(f"{f.key}: md5 mismatch, expected {f.md5}, got {got} ({n} bytes from {f.url})")
    except (requests.ConnectionError, requests.Timeout, requests.exceptions.ChunkedEncodingError) as exc:
        raise _Transient(f"{f.url}: download of {f.key} failed ({_short(exc)})") from None
    except requests.RequestException as exc:
        raise FetchError(f"{f.url}: download of {f.key} failed ({_short(exc)})") from None
    log.info("%s: %d bytes, md5 verified", f.key, n)


def _check_status(resp, url: str) -> None:
    code = resp.status_code
    if code < 400:
        return
    msg = f"{url}: HTTP {code} {resp.reason or ''}".rstrip()
    if code == 429 or code >= 500:
        raise _Transient(msg)
    raise FetchError(msg)


def _looks_like_html(head: bytes) -> bool:
    s = head.lstrip(b"\xef\xbb\xbf \t\r\n").lower()
    return s.startswith(b"<!doctype") or s.startswith(b"<html")


def _md5(path: Path) -> str:
    digest = hashlib.md5()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _short(exc: BaseException) -> str:
    """The root cause of a requests/urllib3 error in a few words (not "Max retries exceeded")."""
    seen = set()
    while id(exc) not in seen:
        seen.add(id(exc))
        inner = getattr(exc, "reason", None)
        if not isinstance(inner, BaseException):
            inner = exc.args[0] if exc.args and isinstance(exc.args[0], BaseException) else None
        if inner is None:
            break
        exc = inner
    text = " ".join(str(exc).split())
    m = re.search(r"\[Errno -?\d+\] [^'\")]+", text)
    if m:
        return m.group(0)
    return f"{type(exc).__name__}: {text[:160]}" if text else type(exc).__name__


# ---------------------------------------------------------------- names and archives


def _safe_target(dest: Path, key: str) -> Path:
    """``dest/key`` if ``key`` is a plain relative name that stays inside ``dest``."""
    parts = PurePosixPath(key).parts
    bad = (
        not parts
        or key.startswith(("/", "\\"))
        or "\\" in key
        or re.match(r"^[A-Za-z]:", key)
        or any(p in (".", "..") or not _SAFE_PART.match(p) for p in parts)
        or key == MANIFEST
    )
    if bad:
        raise FetchError(f"remote file name {key!r} is unsafe (absolute, '..', or odd characters); refused")
    target = dest.joinpath(*parts)
    root = dest.resolve()
    if root not in target.resolve().parents:
        raise FetchError(f"remote file name {key!r} would leave {dest}; refused")
    return target


def _is_archive(name: str) -> bool:
    return name.lower().endswith(_ARCHIVE_SUFFIXES)


def _archive_stem(name: str) -> str:
    low = name.lower()
    for suf in _ARCHIVE_SUFFIXES:
        if low.endswith(suf):
            return name[: -len(suf)]
    return name  # pragma: no cover


def _extract(archive: Path, fresh: bool) -> Path:
    """Extract ``archive`` into ``<its folder>/<stem>/`` via a temporary folder and a rename.

    An existing extraction is kept unless the archive was just downloaded again (the
    rename makes an existing folder a complete one).
    """
    folder = archive.parent / _archive_stem(archive.name)
    if folder.is_dir() and not fresh:
        return folder
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=archive.parent))
    try:
        if archive.name.lower().endswith(".zip"):
            _extract_zip(archive, tmp)
        else:
            _extract_tar(archive, tmp)
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def _check_member(archive: Path, name: str) -> None:
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name) or ".." in parts:
        raise FetchError(f"{archive.name}: member {name!r} would leave the extraction folder; refused")


def _extract_zip(archive: Path, out: Path) -> None:
    try:
        with zipfile.ZipFile(archive) as zf:
            members = zf.infolist()
            for m in members:
                _check_member(archive, m.filename)
                if stat.S_ISLNK(m.external_attr >> 16):
                    raise FetchError(f"{archive.name}: member {m.filename!r} is a link; refused")
            zf.extractall(out)
    except zipfile.BadZipFile as exc:
        raise FetchError(f"{archive.name}: not a valid zip archive ({exc})") from None


def _extract_tar(archive: Path, out: Path) -> None:
    try:
        with tarfile.open(archive) as tf:
            members = tf.getmembers()
            for m in members:
                _check_member(archive, m.name)
                if not (m.isfile() or m.isdir()):
                    raise FetchError(f"{archive.name}: member {m.name!r} is a link or special file; refused")
            tf.extractall(out, members=members, filter="data")
    except tarfile.TarError as exc:
        raise FetchError(f"{archive.name}: not a valid tar archive ({exc})") from None

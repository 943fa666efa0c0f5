"""A user's own recordings (or RODARE's files): text or numpy files of time, x, y.

Formats
-------
* CSV / TSV / whitespace- or semicolon-separated text (``.csv .tsv .txt .dat``), with or
  without a header line. Lines starting with ``#`` and blank lines are skipped. With a
  header, columns are found by name (case-insensitive, a unit in brackets ignored):
  time ``t, time, timestamp, time_s, t_s, seconds`` (or ``time_ms, t_ms`` in milliseconds),
  x ``x, x_pos, pos_x, cx, centroid_x, ...``, y likewise. Without a header the first three
  columns are time, x, y. Other columns are ignored.
* ``.npy``: a numeric array ``(n, 3)`` or ``(3, n)`` (time, x, y), or a structured array
  with named fields; ``.npz``: arrays named as above (``t``/``time``, ``x``, ``y``).

Time is in seconds. Ts is the median spacing; sampling must be uniform (see
:func:`infer_ts`). Every problem raises :class:`DataError` with one line naming the file.
"""

from __future__ import annotations

import io
import re
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..errors import DataError
from .segments import Segment

#: file extensions :func:`load_file` reads
SUPPORTED = (".csv", ".tsv", ".txt", ".dat", ".npy", ".npz")
#: relative tolerance of each sample spacing around the median (see :func:`infer_ts`)
RTOL = 0.01
#: a spacing above this many Ts is a gap
GAP_FACTOR = 1.5
#: a first timestamp above this is taken for epoch seconds (1973 onwards)
EPOCH_MIN = 1e8

_TIME = {"t", "time", "times", "timestamp", "timestamps", "time_s", "t_s", "timestamp_s", "seconds", "sec"}
_TIME_MS = {"time_ms", "t_ms", "timestamp_ms"}
_AXIS = {
    ax: {ax, f"{ax}_pos", f"{ax}pos", f"pos_{ax}", f"{ax}_position", f"position_{ax}", f"c{ax}", f"{ax}_px",
         f"{ax}_c", f"centroid_{ax}", f"center_{ax}", f"centre_{ax}", f"{ax}_center", f"{ax}_centre", f"beam_{ax}"}
    for ax in ("x", "y")
}


def load_file(path, *, min_samples: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Read one recording: ``t`` (n,) in seconds as stored and ``xy`` (2, n), both float64.

    Checks that every value is finite, time strictly increases and there are at least
    ``min_samples`` samples; Ts and uniformity are :func:`infer_ts`'s job.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in SUPPORTED:
        raise DataError(f"{path}: unsupported file type {ext or '(none)'!r}, expected one of {' '.join(SUPPORTED)}")
    if not path.is_file():
        raise DataError(f"{path}: file not found")
    if path.stat().st_size == 0:
        raise DataError(f"{path}: empty file")
    if ext == ".npy":
        t, x, y, where = _read_npy(path)
    elif ext == ".npz":
        t, x, y, where = _read_npz(path)
    else:
        t, x, y, where = _read_text(path)
    cols = {"time": t, "x": x, "y": y}
    n = len(t)
    if n == 0:
        raise DataError(f"{path}: no data rows")
    bad = np.zeros(n, dtype=bool)
    for v in cols.values():
        bad |= ~np.isfinite(v)
    if bad.any():
        i = int(np.argmax(bad))
        name = next(k for k, v in cols.items() if not np.isfinite(v[i]))
        raise DataError(f"{path}: missing or non-finite value ({float(cols[name][i])}) in column {name!r} at {where(i)}"
                        f" ({int(bad.sum())} bad row(s) in all)")
    if n < min_samples:
        raise DataError(f"{path}: too short, {n} sample(s), need at least {min_samples} (one window plus the horizon)")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        what = "goes backwards" if dt[i - 1] < 0 else "repeats"
        raise DataError(f"{path}: time {what} at {where(i)} (t = {float(t[i])!r} after {float(t[i - 1])!r})")
    return t, np.vstack([x, y])


def infer_ts(t, path, *, rtol: float = RTOL) -> float:
    """Sample period: the median spacing of ``t``, after checking the sampling is uniform.

    A spacing above 1.5 Ts is a gap; any other spacing must be within ``rtol`` (1 %) of Ts,
    which tolerates float rounding of epoch timestamps (about 0.2 % at Ts = 0.244 ms) but
    not a drifting or irregular clock. Both raise :class:`DataError` naming where.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or len(t) < 2:
        raise DataError(f"{path}: need at least 2 timestamps to infer the sample period, got {t.size}")
    dt = np.diff(t)
    if not np.isfinite(dt).all() or (dt <= 0).any():
        i = int(np.argmax(~np.isfinite(dt) | (dt <= 0)))
        raise DataError(f"{path}: time does not increase at sample {i + 1} (t = {float(t[i + 1])!r} after {float(t[i])!r})")
    ts = float(np.median(dt))
    gaps = dt > GAP_FACTOR * ts
    if gaps.any():
        i = int(np.argmax(gaps))
        raise DataError(
            f"{path}: gap of {dt[i]:.6g} s ({dt[i] / ts:.1f} Ts, Ts = {ts:.6g} s) after t = {float(t[i])!r} s"
            f" (sample {i}); {int(gaps.sum())} gap(s) in all"
        )
    off = np.abs(dt - ts) > rtol * ts
    if off.any():
        i = int(np.argmax(off))
        raise DataError(
            f"{path}: non-uniform sampling, spacing {dt[i]:.6g} s after sample {i} differs from the median"
            f" Ts = {ts:.6g} s by more than {rtol:.0%} ({int(off.sum())} such spacing(s))"
        )
    return ts


def load_folder(
    folder,
    *,
    train_segment: int = 0,
    min_samples: int = 2005,
    source: str = "local",
    units: str = "px",
    provenance_prefix: str = "",
    rtol: float = RTOL,
) -> list[Segment]:
    """Every supported file under ``folder`` (recursive; hidden names skipped) as one segment each.

    Segments are ordered by start time: the first timestamp when it is absolute (epoch
    seconds, ``t[0] > 1e8``), else the file's modification time (ties: by path). The
    segment at position ``train_segment`` in that order trains, all others test.
    ``segment_id`` is the file stem with other characters than ``[A-Za-z0-9_-]`` made
    ``_``, and ``_2``, ``_3`` ... appended to repeats. ``provenance`` is
    ``provenance_prefix`` + the path relative to ``folder``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: recordings folder not found")
    files = sorted(
        p for p in folder.rglob("*")
        if p.suffix.lower() in SUPPORTED and p.is_file()
        and not any(part.startswith(".") for part in p.relative_to(folder).parts)
    )
    if not files:
        raise DataError(f"{folder}: no recordings found (expected files ending {' '.join(SUPPORTED)})")
    if not 0 <= train_segment < len(files):
        raise DataError(f"{folder}: train_segment {train_segment} is out of range, the folder holds {len(files)} recording(s)")
    loaded = []
    for p in files:
        t, xy = load_file(p, min_samples=min_samples)
        ts = infer_ts(t, p, rtol=rtol)
        if t[0] > EPOCH_MIN:
            start, basis = float(t[0]), "timestamps"
        else:
            start, basis = p.stat().st_mtime, "mtime"
        loaded.append((start, p.relative_to(folder).as_posix(), p, xy, ts, basis))
    loaded.sort(key=lambda r: (r[0], r[1]))
    segments, used = [], set()
    for pos, (start, rel, p, xy, ts, basis) in enumerate(loaded):
        sid = _unique(_sanitise(p.stem), used)
        segments.append(
            Segment(
                segment_id=sid,
                xy=np.ascontiguousarray(xy, dtype=np.float64),
                ts=ts,
                start_time=datetime.fromtimestamp(start, tz=timezone.utc).isoformat(timespec="milliseconds"),
                role="train" if pos == train_segment else "test",
                source=source,
                provenance=f"{provenance_prefix}{rel}",
                units=units,
                extra={"path": str(p), "start_from": basis},
            )
        )
    return segments


# ---------------------------------------------------------------- readers


def _norm(name: str) -> str:
    name = re.sub(r"[\[(].*?[\])]", "", str(name)).strip().lower()
    return re.sub(r"[^a-z0-9]+", "_", name).strip("_")


def _pick(names: list[str], path: Path, what: str) -> tuple[int, int, int, float]:
    """Indices of the time, x and y columns among ``names``, and the time scale to seconds."""
    norm = [_norm(n) for n in names]

    def find(cands):
        return next((i for i, n in enumerate(norm) if n in cands), None)

    it, scale = find(_TIME), 1.0
    if it is None:
        it, scale = find(_TIME_MS), 1e-3
    ix, iy = find(_AXIS["x"]), find(_AXIS["y"])
    missing = [k for k, i in (("time", it), ("x", ix), ("y", iy)) if i is None]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)} among {what} {names} (expected e.g. t, x, y)")
    return it, ix, iy, scale


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _read_text(path: Path):
    import pandas as pd

    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    rows = [(k + 1, ln) for k, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise DataError(f"{path}: empty file (no data lines)")
    first = rows[0][1]
    if path.suffix.lower() == ".tsv" or "\t" in first:
        sep = "\t"
    elif "," in first:
        sep = ","
    elif ";" in first:
        sep = ";"
    else:
        sep = None
    fields = [f.strip().strip('"\'') for f in (first.split(sep) if sep else first.split())]
    header = any(not _is_number(f) for f in fields)
    if header:
        it, ix, iy, scale = _pick(fields, path, "header columns")
        rows = rows[1:]
        if not rows:
            raise DataError(f"{path}: no data rows after the header")
    else:
        if len(fields) < 3:
            raise DataError(f"{path}: missing columns, {len(fields)} column(s) without a header, expected time, x, y")
        it, ix, iy, scale = 0, 1, 2, 1.0
    lines = np.array([k for k, _ in rows])

    def where(i):
        return f"line {lines[i]}"

    body = "\n".join(ln for _, ln in rows)
    try:
        frame = pd.read_csv(io.StringIO(body), sep=sep or r"\s+", header=None, skipinitialspace=True,
                            quotechar='"', engine="c", low_memory=False)
    except pd.errors.ParserError as exc:
        msg = " ".join(str(exc).split())
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", msg)
        if m and int(m.group(2)) <= len(lines):
            msg = f"at line {lines[int(m.group(2)) - 1]}: expected {m.group(1)} fields, saw {m.group(3)}"
        raise DataError(f"{path}: rows do not have the same number of columns ({msg})") from None
    if max(it, ix, iy) >= frame.shape[1]:
        raise DataError(f"{path}: missing columns, data rows have {frame.shape[1]} column(s) but time, x, y need {max(it, ix, iy) + 1}")
    out = []
    for name, i in (("time", it), ("x", ix), ("y", iy)):
        col = frame.iloc[:, i]
        num = pd.to_numeric(col, errors="coerce")
        bad = col.notna().to_numpy() & num.isna().to_numpy()
        if bad.any():
            k = int(np.argmax(bad))
            raise DataError(f"{path}: non-numeric value {str(col.iloc[k])!r} in column {name!r} at {where(k)}")
        out.append(num.to_numpy(dtype=np.float64))
    return out[0] * scale, out[1], out[2], where


def _read_npy(path: Path):
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise DataError(f"{path}: not a readable numeric .npy file ({' '.join(str(exc).split())})") from None
    if arr.dtype.names:
        it, ix, iy, scale = _pick(list(arr.dtype.names), path, "fields")
        names = arr.dtype.names
        cols = [arr[names[i]] for i in (it, ix, iy)]
        cols[0] = cols[0] * scale
    else:
        if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number):
            raise DataError(f"{path}: expected a numeric array (n, 3) or (3, n) of time, x, y, got {arr.dtype} {arr.shape}")
        if arr.shape[1] == 3:
            cols = [arr[:, 0], arr[:, 1], arr[:, 2]]
        elif arr.shape[0] == 3:
            cols = [arr[0], arr[1], arr[2]]
        else:
            raise DataError(f"{path}: missing columns, expected an array (n, 3) or (3, n) of time, x, y, got {arr.shape}")
    return (*(_float(c, path) for c in cols), lambda i: f"sample {i}")


def _read_npz(path: Path):
    try:
        with np.load(path, allow_pickle=False) as z:
            keys = list(z.files)
            it, ix, iy, scale = _pick(keys, path, "arrays")
            cols = [z[keys[i]] for i in (it, ix, iy)]
    except DataError:
        raise
    except (OSError, ValueError, EOFError, KeyError) as exc:
        raise DataError(f"{path}: not a readable .npz file ({' '.join(str(exc).split())})") from None
    cols = [np.ravel(c) if np.ndim(c) == 2 and 1 in np.shape(c) else c for c in cols]
    if any(np.ndim(c) != 1 for c in cols) or len({len(c) for c in cols}) != 1:
        raise DataError(f"{path}: arrays time, x, y must be 1-D of one length, got shapes {[np.shape(c) for c in cols]}")
    return _float(cols[0], path) * scale, _float(cols[1], path), _float(cols[2], path), lambda i: f"sample {i}"


def _float(a, path: Path) -> np.ndarray:
    try:
        return np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{path}: non-numeric values (dtype {np.asarray(a).dtype})") from None


def _sanitise(stem: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", stem).strip("_") or "segment"


def _unique(sid: str, used: set) -> str:
    out, k = sid, 2
    while out in used:
        out, k = f"{sid}_{k}", k + 1
    used.add(out)
    return out


__all__ = ["SUPPORTED", "load_file", "infer_ts", "load_folder"]

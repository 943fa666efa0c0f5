"""A user's own recordings (or RODARE's files): text, numpy, MATLAB or HDF5 files of time, x, y.

Formats
-------
* CSV / TSV / semicolon- or whitespace-separated text (``.csv .tsv .txt .dat``), with or
  without a header line. Lines starting with ``#`` and blank lines are skipped. The
  separator is the first of tab, ``;``, ``,`` that splits the first line and the first
  data line alike (else whitespace). Decimal commas (``0,183``) are recognised where the
  separator is not a comma (``data.decimal`` forces either).
* ``.npy``: a numeric array ``(n, 3)`` or ``(3, n)`` (time, x, y), or a structured array
  with named fields; ``.npz``: arrays named as below.
* ``.mat`` (MATLAB v4-v7.2 via ``scipy.io.loadmat``; v7.3 files are HDF5): variables named
  as below, or the fields of a single struct, or a single ``(n, 3)`` / ``(3, n)`` matrix.
* ``.h5 .hdf5`` (``h5py``): datasets anywhere in the file, matched by their last path
  component (or the fields of a compound dataset), or a single ``(n, 3)`` / ``(3, n)``
  dataset.

Columns are found by name (case-insensitive; a unit in brackets, ``Time [ms]``, is read
as the time unit): time is a name made of words like ``t, time, timestamp, zeit,
seconds`` (``time_ms``: milliseconds), x a name with a word ``x`` (``X``, ``x_pos``,
``X centroid [px]``, ``cx``, ``pos_x``), y likewise; where several columns would do, the
one with a position word (``pos``, ``centroid``, ``center`` ...) wins. Without a header the
first three columns are time, x, y. Whatever detection cannot guess is named in the
config (:class:`ReadOptions`): ``data.columns.{time,x,y}`` (a name, or a 0-based
position for header-less text), ``data.time_unit`` (``auto s ms us ns datetime``),
``data.time_format`` (a ``strftime`` format for date-time text) and ``data.decimal``
(``auto . ,``); every error that one of them would fix names it.

Time is numeric (seconds unless a unit says otherwise) or date-time text
(``2024-05-13 10:15:00.000244``, ISO 8601 with or without ``T`` and offset;
``13.05.2024 10:15:00,000244``; anything else with ``data.time_format``). Date-times
become epoch seconds (a time without an offset is read as UTC: the clock value is kept),
so they also give each recording its true start time. Ts is the mean spacing after
checking the sampling is uniform (see :func:`infer_ts`). Every problem raises
:class:`DataError` with one line naming the file.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..config import schema_default
from ..errors import DataError
from .segments import Segment

#: file extensions :func:`load_file` reads
SUPPORTED = (".csv", ".tsv", ".txt", ".dat", ".npy", ".npz", ".mat", ".h5", ".hdf5")
#: relative tolerance of each sample spacing around the median (see :func:`infer_ts`)
RTOL = 0.01
#: a spacing above this many Ts is a gap
GAP_FACTOR = 1.5
#: a first timestamp above this is taken for epoch seconds (1973 onwards)
EPOCH_MIN = 1e8

#: seconds per unit, for ``data.time_unit`` and units written in names (``Time [ms]``, ``t_us``)
UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_UNIT_WORDS = {
    "s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s", "sekunden": "s",
    "ms": "ms", "msec": "ms", "millisecond": "ms", "milliseconds": "ms", "millisekunden": "ms",
    "us": "us", "µs": "us", "μs": "us", "usec": "us", "microsecond": "us", "microseconds": "us",
    "ns": "ns", "nsec": "ns", "nanosecond": "ns", "nanoseconds": "ns",
}
TIME_UNITS = ("auto", *UNITS, "datetime")
_TIME_WORDS = {"t", "time", "times", "timestamp", "timestamps", "zeit", "zeitstempel", "datetime", "date_time",
               "seconds", "sec", "secs", "elapsed", "tstamp"}
_POSITION_WORDS = {"pos", "position", "centroid", "center", "centre", "cog", "com", "mean", "schwerpunkt",
                   "mitte", "lage", "beam"}
#: date-time text (the first few characters are enough to tell)
_DATETIME_RE = re.compile(r"^\s*(\d{4}-\d{1,2}-\d{1,2}[ T_]\d{1,2}:\d{2}|\d{1,2}\.\d{1,2}\.\d{4}[ T_]\d{1,2}:\d{2})")
#: formats tried, in order, for date-time text when ``data.time_format`` is not set
_DATETIME_FORMATS = ("ISO8601", "%d.%m.%Y %H:%M:%S.%f", "%d.%m.%Y %H:%M:%S")
_COMMA_NUMBER = re.compile(r"^[+-]?\d+,\d+([eE][+-]?\d+)?$")


@dataclass(frozen=True)
class ReadOptions:
    """What detection cannot guess: the config's ``data.columns``, ``time_unit``,
    ``time_format`` and ``decimal`` (all ``None`` / ``"auto"``: detect)."""

    columns: dict = field(default_factory=lambda: schema_default("data.columns"))
    time_unit: str = schema_default("data.time_unit")
    time_format: str | None = schema_default("data.time_format")
    decimal: str = schema_default("data.decimal")
    gaps: dict = field(default_factory=lambda: schema_default("data.gaps"))  # data.gaps: mode, max_frames, method

    @classmethod
    def from_config(cls, data: dict) -> "ReadOptions":
        """From the validated ``data`` section (the schema fills every key)."""
        return cls(columns=dict(data["columns"]), time_unit=data["time_unit"], time_format=data["time_format"],
                   decimal=data["decimal"], gaps=dict(data.get("gaps") or schema_default("data.gaps")))

    def column(self, key: str):
        return self.columns.get(key)


AUTO = ReadOptions()


def load_file(path, *, min_samples: int = 2, options: ReadOptions = AUTO) -> tuple[np.ndarray, np.ndarray]:
    """Read one recording: ``t`` (n,) in seconds (epoch seconds for date-times) and ``xy`` (2, n).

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
    reader = {".npy": _read_npy, ".npz": _read_npz, ".mat": _read_mat, ".h5": _read_h5, ".hdf5": _read_h5}.get(ext, _read_text)
    t, x, y, where = reader(path, options)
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
    """Sample period of ``t``: the mean spacing, after checking the sampling is uniform.

    The checks use the median spacing: one above 1.5 times it is a gap; any other spacing
    must be within ``rtol`` (1 %) of it, which tolerates float rounding of epoch timestamps
    (about 0.2 % at Ts = 0.244 ms) and timestamps written to the microsecond (244 or 245 us)
    but not a drifting or irregular clock. Both raise :class:`DataError` naming where. The
    mean spacing ``(t[-1] - t[0]) / (n - 1)`` is returned: unlike the median it is not
    quantised by the timestamps' resolution.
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
    return float((t[-1] - t[0]) / (len(t) - 1))


#: fill methods of ``data.gaps.method``
GAP_METHODS = ("linear", "hold")


def fill_gaps(t, xy, path, gaps: dict | None = None, *, rtol: float = RTOL):
    """``(t, xy, filled)``: a recording with dropped frames made uniform, or a :class:`DataError`.

    A spacing of ``k + 1`` sample periods (within ``rtol``, the median spacing being Ts) is ``k``
    dropped frames. ``data.gaps`` (``gaps``): ``mode: refuse`` refuses any; ``fill`` inserts them
    (``method: linear`` between the neighbouring frames, ``hold``: the frame before) as long as
    the recording misses at most ``max_frames`` frames in all, and refuses it otherwise, naming
    the file, the time and length of its longest gap and the option. ``filled (n,)`` is True
    on inserted frames (saved in the segment, counted in ``data/summary.csv``). Spacings that are
    no whole number of Ts are left to :func:`infer_ts` (non-uniform sampling).
    """
    g = schema_default("data.gaps") if gaps is None else {**schema_default("data.gaps"), **gaps}
    t = np.asarray(t, dtype=np.float64)
    xy = np.asarray(xy, dtype=np.float64)
    none = np.zeros(t.size, dtype=bool)
    if t.size < 3:
        return t, xy, none
    dt = np.diff(t)
    if not np.isfinite(dt).all() or (dt <= 0).any():
        return t, xy, none  # infer_ts names it
    ts = float(np.median(dt))
    steps = np.round(dt / ts)
    gap = (steps >= 2) & (np.abs(dt - steps * ts) <= rtol * ts * steps)
    if not gap.any():
        return t, xy, none
    missing = (steps[gap] - 1).astype(int)
    where = np.nonzero(gap)[0]
    longest = int(np.argmax(missing))
    i, k = int(where[longest]), int(missing[longest])
    desc = (f"{path}: {int(missing.sum())} dropped frame(s) in {where.size} gap(s); the longest, {k} frame(s) "
            f"({k * ts * 1e3:.3g} ms), after t = {float(t[i])!r} s (sample {i})")
    if g["mode"] == "refuse":
        raise DataError(f"{desc}; data.gaps.mode is refuse (fill fills up to data.gaps.max_frames)")
    if g["method"] not in GAP_METHODS:
        raise DataError(f"data.gaps.method: expected one of {', '.join(GAP_METHODS)}, got {g['method']!r}")
    if int(missing.sum()) > int(g["max_frames"]):
        raise DataError(f"{desc}: more than data.gaps.max_frames = {int(g['max_frames'])} in all; raise it to fill "
                        f"them ({g['method']}), or cut the recording")
    reps = np.ones(t.size, dtype=int)
    reps[where] += missing  # sample i is followed by its missing frames
    src = np.repeat(np.arange(t.size), reps)  # index of the frame each output sample copies / starts from
    pos = np.concatenate([np.arange(r) for r in reps])  # 0 on recorded frames, 1.. on inserted ones
    filled = pos > 0
    frac = pos / reps[src]
    t_new = t[src] + pos * (dt[np.minimum(src, dt.size - 1)] / reps[src])
    nxt = np.minimum(src + 1, t.size - 1)
    if g["method"] == "linear":
        xy_new = xy[:, src] + (xy[:, nxt] - xy[:, src]) * frac[None, :]
    else:
        xy_new = xy[:, src]
    return t_new, xy_new, filled


def load_folder(
    folder,
    *,
    train_segment: int = 0,
    min_samples: int = 2005,
    source: str = "local",
    units: str = "px",
    provenance_prefix: str = "",
    rtol: float = RTOL,
    options: ReadOptions = AUTO,
) -> list[Segment]:
    """Every supported file under ``folder`` (recursive; hidden names skipped) as one segment each.

    Segments are ordered by start time: the first timestamp when it is absolute (epoch
    seconds, ``t[0] > 1e8``, or a date-time), else the file's modification time (ties: by
    path). ``options`` names columns, time unit and decimal separator (:class:`ReadOptions`). The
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
        t, xy = load_file(p, min_samples=min_samples, options=options)
        t, xy, filled = fill_gaps(t, xy, p, options.gaps, rtol=rtol)
        ts = infer_ts(t, p, rtol=rtol)
        if t[0] > EPOCH_MIN:
            start, basis = float(t[0]), "timestamps"
        else:
            start, basis = p.stat().st_mtime, "mtime"
        loaded.append((start, p.relative_to(folder).as_posix(), p, xy, ts, basis, filled))
    loaded.sort(key=lambda r: (r[0], r[1]))
    segments, used = [], set()
    for pos, (start, rel, p, xy, ts, basis, filled) in enumerate(loaded):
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
                filled=filled if filled.any() else None,
                extra={"path": str(p), "start_from": basis},
            )
        )
    return segments


# ---------------------------------------------------------------- column names


def _words(name) -> tuple[list[str], str | None]:
    """Lower-case words of a column name, and the unit written in brackets (``Time [ms]``)."""
    raw = str(name)
    m = re.search(r"[\[(]\s*([^\])]*?)\s*[\])]", raw)
    bracket = m.group(1).strip().lower() if m else None
    base = re.sub(r"[\[(].*?[\])]", " ", raw).lower()
    return [w for w in re.split(r"[^0-9a-zäöüßµμ]+", base) if w], bracket


def _score(key: str, words: list[str]) -> int:
    """How well a name made of ``words`` fits column ``key``: 0 not at all, 3 best."""
    if not words:
        return 0
    if key == "time":
        if not any(w in _TIME_WORDS for w in words):
            return 0
        return 3 if words[0] in _TIME_WORDS and len(words) <= 2 else 1
    glued = {f"c{key}", f"{key}c", f"{key}pos", f"pos{key}", f"{key}position", f"{key}centroid", f"{key}center",
             f"{key}centre", f"{key}px"}
    if key not in words and not glued & set(words):
        return 0
    if words == [key]:
        return 3
    return 2 if glued & set(words) or _POSITION_WORDS & set(words) else 1


def _pick(names: list, path: Path, what: str, options: ReadOptions,
          leaf: bool = False) -> tuple[int, int, int, float | None]:
    """Indices of the time, x and y columns among ``names``, and the seconds per unit
    of time that the time column's name gives (``None``: it gives none). ``leaf``: the
    names are HDF5 paths, detected by their last component, named in the config by
    either."""
    names = [str(n) for n in names]
    found: dict[str, int] = {}
    for key in ("time", "x", "y"):
        want = options.column(key)
        if want is None:
            continue
        if isinstance(want, int) and not isinstance(want, bool):
            if not 0 <= want < len(names):
                raise DataError(f"{path}: data.columns.{key} is {want}, but there are only {len(names)} {what}")
            found[key] = want
            continue
        target = str(want).strip().lower()
        hits = [i for i, n in enumerate(names)
                if n.strip().lower() == target or (leaf and n.strip().lower().rsplit("/", 1)[-1] == target)]
        hits = hits if len(hits) == 1 else [i for i in hits if names[i].strip().lower() == target] or hits
        if not hits:
            raise DataError(f"{path}: data.columns.{key} is {want!r}, which names none of the {what} {names}")
        found[key] = hits[0]
    words = [_words(n.rsplit("/", 1)[-1] if leaf else n) for n in names]
    taken = set(found.values())
    for key in ("time", "x", "y"):
        if key in found:
            continue
        scores = [(_score(key, w), i) for i, (w, _) in enumerate(words) if i not in taken]
        best = max((s for s, _ in scores), default=0)
        if best == 0:
            continue
        top = [i for s, i in scores if s == best]
        if len(top) > 1:
            raise DataError(f"{path}: column {key} is ambiguous among {what} {[names[i] for i in top]};"
                            f" set data.columns.{key} to one of them")
        found[key] = top[0]
        taken.add(top[0])
    missing = [k for k in ("time", "x", "y") if k not in found]
    if missing:
        keys = ", ".join(f"data.columns.{k}" for k in missing)
        raise DataError(f"{path}: missing column(s) {', '.join(missing)} among {what} {names}"
                        f" (expected e.g. t, x, y; or set {keys})")
    tw, bracket = words[found["time"]]
    unit = _UNIT_WORDS.get(bracket) if bracket else None
    if unit is None:
        unit = next((_UNIT_WORDS[w] for w in tw if w in _UNIT_WORDS), None)
    return found["time"], found["x"], found["y"], (UNITS[unit] if unit else None)


def _positions(n_cols: int, path: Path, what: str, options: ReadOptions) -> tuple[int, int, int]:
    """Time, x, y positions in header-less data: ``data.columns`` positions, else 0, 1, 2."""
    out = []
    for key, default in (("time", 0), ("x", 1), ("y", 2)):
        want = options.column(key)
        if want is None:
            want = default
        elif not isinstance(want, int) or isinstance(want, bool):
            raise DataError(f"{path}: data.columns.{key} is {want!r}, but {what} have no names; give the column's"
                            " 0-based position instead")
        if not 0 <= want < n_cols:
            raise DataError(f"{path}: missing columns, {n_cols} {what} without a header, but {key} is column {want}"
                            " (0-based; set data.columns to the time, x and y positions)")
        out.append(want)
    return tuple(out)


# ---------------------------------------------------------------- values


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _value_like(f: str, comma: bool) -> bool:
    """A data field: a number (with a decimal comma where ``comma``), a date-time, or empty."""
    f = f.strip().strip("\"'")
    return f == "" or _is_number(f) or bool(_DATETIME_RE.match(f)) or (comma and bool(_COMMA_NUMBER.match(f)))


_JOIN_RE = re.compile(r"(\d{4}-\d{1,2}-\d{1,2}|\d{1,2}\.\d{1,2}\.\d{4})[ _](\d{1,2}:\d{2})")


def _join_datetime(line: str) -> str:
    """``2024-05-13 10:15:00`` -> ``2024-05-13T10:15:00`` so whitespace splitting keeps it whole."""
    return _JOIN_RE.sub(r"\1T\2", line)


def _datetimes(values, path: Path, where, options: ReadOptions, joined: bool = False) -> np.ndarray:
    """Date-time text -> epoch seconds (float64); no offset given means UTC."""
    import pandas as pd

    arr = np.asarray(values).ravel()
    s = pd.Series(arr.astype(str) if arr.dtype.kind != "S" else np.char.decode(arr)).str.strip()
    if joined:
        s = s.str.replace(r"(\d)T(\d{1,2}:\d{2})", r"\1 \2", regex=True)
    if options.time_format:
        formats, text = [options.time_format], s
    else:
        formats, text, first = list(_DATETIME_FORMATS), s, str(s.iloc[0])
        if re.match(r"\d{1,2}\.", first):  # dd.mm.yyyy: the formats want a space before the time
            text = text.str.replace(r"(?<=\d)[T_](?=\d{1,2}:\d{2})", " ", regex=True)
        if "," in first:  # a decimal comma in the seconds
            text = text.str.replace(r"(:\d{2}),(\d+)", r"\1.\2", regex=True)
    for fmt in formats:
        try:
            pd.to_datetime(text.iloc[:1], format=fmt, utc=True)
        except (ValueError, TypeError):
            continue
        parsed = pd.to_datetime(text, format=fmt, utc=True, errors="coerce")
        bad = parsed.isna().to_numpy()
        if bad.any():
            k = int(np.argmax(bad))
            raise DataError(f"{path}: date-time {s.iloc[k]!r} in column 'time' at {where(k)} does not parse like the"
                            f" first one ({'format ' + fmt if options.time_format else 'auto-detected'}; set data.time_format)")
        return ((parsed - pd.Timestamp("1970-01-01", tz="UTC")) / pd.Timedelta(seconds=1)).to_numpy(dtype=np.float64)
    hint = "does not match data.time_format" if options.time_format else "is not a date-time this reader knows; set data.time_format"
    raise DataError(f"{path}: time {s.iloc[0]!r} at {where(0)} {hint} (a strftime format, e.g. '%d/%m/%Y %H:%M:%S.%f')")


def _time(values, path: Path, where, options: ReadOptions, name_scale: float | None, joined: bool = False):
    """The time column in seconds: numbers times their unit, or date-times as epoch seconds."""
    arr = np.asarray(values)
    unit = options.time_unit
    if np.issubdtype(arr.dtype, np.datetime64):
        return (arr.astype("datetime64[ns]").astype(np.int64) / 1e9).astype(np.float64)
    numbers = arr.dtype.kind not in "OSU"
    if not numbers:
        sample = next((v for v in arr.ravel()[:10] if str(v).strip() not in ("", "nan")), "")
        sample = sample.decode() if isinstance(sample, bytes) else str(sample)
        numbers = _is_number(sample)
        if not numbers and (unit == "datetime" or options.time_format is not None or _DATETIME_RE.match(sample)):
            return _datetimes(arr, path, where, options, joined)
    if numbers and unit == "datetime":
        raise DataError(f"{path}: data.time_unit is 'datetime' but column 'time' holds numbers; set data.time_unit to"
                        " their unit (s, ms, us, ns)")
    scale = UNITS[unit] if unit in UNITS else (name_scale or 1.0)
    return _numbers(arr, path, where, "time", options) * scale


def _numbers(values, path: Path, where, name: str, options: ReadOptions) -> np.ndarray:
    import pandas as pd

    arr = np.asarray(values)
    if arr.dtype.kind in "biuf":
        return arr.astype(np.float64)
    col = pd.Series(arr.ravel()).map(lambda v: v.decode() if isinstance(v, bytes) else v)
    num = pd.to_numeric(col, errors="coerce")
    bad = col.notna().to_numpy() & num.isna().to_numpy()
    if bad.any():
        k = int(np.argmax(bad))
        value = str(col.iloc[k])
        hint = ""
        if _COMMA_NUMBER.match(value.strip()):
            hint = " (a decimal comma? set data.decimal: ',')"
        elif name == "time" and re.search(r"\d[:/.-]\d", value):
            hint = " (a date-time? set data.time_format, or data.time_unit: datetime)"
        raise DataError(f"{path}: non-numeric value {value!r} in column {name!r} at {where(k)}{hint}")
    return num.to_numpy(dtype=np.float64)


# ---------------------------------------------------------------- readers


def _separator(first: str, second: str, tsv: bool):
    """The column separator (``None``: whitespace) that splits both lines alike into values."""
    cands = ["\t"] if tsv else []
    cands += [c for c in ("\t", ";", ",") if c not in cands]
    for sep in cands + [None]:
        if sep is not None and sep not in first:
            continue
        a = first.split(sep) if sep else _join_datetime(first).split()
        b = second.split(sep) if sep else _join_datetime(second).split()
        if len(a) >= 2 and len(a) == len(b) and all(_value_like(f, sep != ",") for f in b):
            return sep
    # nothing fits: the first separator present (later checks name the problem)
    return next((c for c in cands if c in first), None)


def _read_text(path: Path, options: ReadOptions):
    import pandas as pd

    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    rows = [(k + 1, ln) for k, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise DataError(f"{path}: empty file (no data lines)")
    first = rows[0][1]
    second = rows[1][1] if len(rows) > 1 else first
    sep = _separator(first, second, path.suffix.lower() == ".tsv")
    joined = sep is None and bool(_JOIN_RE.search(second))

    def split(line):
        return line.split(sep) if sep else (_join_datetime(line) if joined else line).split()

    fields = [f.strip().strip("\"'") for f in split(first)]
    data_fields = [f.strip().strip("\"'") for f in split(second)]
    decimal = options.decimal
    if decimal == "auto":
        decimal = "," if sep != "," and any(_COMMA_NUMBER.match(f) for f in fields + data_fields) else "."
    elif decimal == "," and sep == ",":
        raise DataError(f"{path}: data.decimal is ',' but ',' also separates the columns; that file cannot be read")
    header = any(not _value_like(f, decimal == ",") for f in fields)
    if header:
        it, ix, iy, name_scale = _pick(fields, path, "header columns", options)
        rows = rows[1:]
        if not rows:
            raise DataError(f"{path}: no data rows after the header")
    else:
        if len(fields) < 3 and all(options.column(k) is None for k in ("time", "x", "y")):
            raise DataError(f"{path}: missing columns, {len(fields)} column(s) without a header, expected time, x, y")
        it, ix, iy = _positions(len(fields), path, "columns", options)
        name_scale = None
    lines = np.array([k for k, _ in rows])

    def where(i):
        return f"line {lines[i]}"

    body = "\n".join((_join_datetime(ln) if joined else ln) for _, ln in rows)
    time_text = options.time_unit == "datetime" or options.time_format is not None or bool(
        _DATETIME_RE.match((data_fields if header else fields)[it] if it < len(data_fields) else ""))
    try:
        frame = pd.read_csv(io.StringIO(body), sep=sep or r"\s+", header=None, skipinitialspace=True,
                            quotechar='"', engine="c", low_memory=False, decimal=decimal,
                            dtype={it: str} if time_text else None)
    except pd.errors.ParserError as exc:
        msg = " ".join(str(exc).split())
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", msg)
        if m and int(m.group(2)) <= len(lines):
            msg = f"at line {lines[int(m.group(2)) - 1]}: expected {m.group(1)} fields, saw {m.group(3)}"
        raise DataError(f"{path}: rows do not have the same number of columns ({msg})") from None
    if max(it, ix, iy) >= frame.shape[1]:
        raise DataError(f"{path}: missing columns, data rows have {frame.shape[1]} column(s) but time, x, y need {max(it, ix, iy) + 1}")
    t = _time(frame.iloc[:, it].to_numpy(), path, where, options, name_scale, joined)
    x = _numbers(frame.iloc[:, ix].to_numpy(), path, where, "x", options)
    y = _numbers(frame.iloc[:, iy].to_numpy(), path, where, "y", options)
    return t, x, y, where


def _sample(i):
    return f"sample {i}"


def _from_named(cols: dict, path: Path, what: str, options: ReadOptions, leaf: bool = False):
    """Time, x, y from named 1-D arrays (fields, variables, datasets)."""
    names = list(cols)
    it, ix, iy, name_scale = _pick(names, path, what, options, leaf)
    arrs = [np.asarray(cols[names[i]]) for i in (it, ix, iy)]
    arrs = [np.ravel(a) if a.ndim == 2 and 1 in a.shape else a for a in arrs]
    if any(a.ndim != 1 for a in arrs) or len({len(a) for a in arrs}) != 1:
        raise DataError(f"{path}: {what} time, x, y must be 1-D of one length, got shapes {[a.shape for a in arrs]}"
                        f" ({', '.join(names[i] for i in (it, ix, iy))})")
    t = _time(arrs[0], path, _sample, options, name_scale)
    return t, _float(arrs[1], path), _float(arrs[2], path), _sample


def _from_matrix(arr, path: Path, options: ReadOptions):
    """Time, x, y from one numeric matrix ``(n, k)`` or ``(k, n)``, by column position."""
    arr = np.asarray(arr)
    if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number):
        raise DataError(f"{path}: expected a numeric array (n, 3) or (3, n) of time, x, y, got {arr.dtype} {arr.shape}")
    if arr.shape[1] == 3 or (arr.shape[0] != 3 and arr.shape[1] < arr.shape[0]):
        cols = arr.T
    elif arr.shape[0] == 3 or arr.shape[0] < arr.shape[1]:
        cols = arr
    else:  # pragma: no cover - square
        cols = arr.T
    if cols.shape[0] < 3 and all(options.column(k) is None for k in ("time", "x", "y")):
        raise DataError(f"{path}: missing columns, expected an array (n, 3) or (3, n) of time, x, y, got {arr.shape}")
    it, ix, iy = _positions(cols.shape[0], path, "columns", options)
    scale = UNITS[options.time_unit] if options.time_unit in UNITS else 1.0
    return _float(cols[it], path) * scale, _float(cols[ix], path), _float(cols[iy], path), _sample


def _read_npy(path: Path, options: ReadOptions):
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise DataError(f"{path}: not a readable numeric .npy file ({' '.join(str(exc).split())})") from None
    if arr.dtype.names:
        return _from_named({n: arr[n] for n in arr.dtype.names}, path, "fields", options)
    return _from_matrix(arr, path, options)


def _read_npz(path: Path, options: ReadOptions):
    try:
        with np.load(path, allow_pickle=False) as z:
            cols = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError) as exc:
        raise DataError(f"{path}: not a readable .npz file ({' '.join(str(exc).split())})") from None
    return _from_named(cols, path, "arrays", options)


def _read_mat(path: Path, options: ReadOptions):
    """MATLAB v4-v7.2 with scipy; v7.3 (HDF5 inside) with h5py."""
    from scipy.io import loadmat

    try:
        mat = loadmat(path, squeeze_me=False, struct_as_record=True)
    except NotImplementedError:  # v7.3
        return _read_h5(path, options)
    except (OSError, ValueError, TypeError) as exc:
        raise DataError(f"{path}: not a readable MATLAB file ({' '.join(str(exc).split())})") from None
    variables = {k: v for k, v in mat.items() if not k.startswith("__")}
    if len(variables) == 1:
        (name, only), = variables.items()
        if only.dtype.names:  # one struct: its fields
            if only.size != 1:
                raise DataError(f"{path}: struct {name!r} is an array of {only.size} structs, expected one")
            return _from_named({f: only[f].item() for f in only.dtype.names}, path, f"fields of struct {name!r}", options)
        if only.ndim == 2 and 1 not in only.shape:
            return _from_matrix(only, path, options)
    return _from_named({k: _mat_column(v) for k, v in variables.items()}, path, "variables", options)


def _mat_column(v):
    """A MATLAB variable as a 1-D array: cell arrays of strings become strings."""
    v = np.asarray(v)
    if v.dtype == object:
        return np.array([str(np.asarray(e).ravel()[0]) if np.size(e) else "" for e in v.ravel()])
    return v


def _read_h5(path: Path, options: ReadOptions):
    try:
        import h5py
    except ImportError:  # pragma: no cover - a dependency
        raise DataError(f"{path}: reading HDF5 needs h5py (pip install h5py)") from None
    cols: dict[str, np.ndarray] = {}
    matrices = []
    try:
        with h5py.File(path, "r") as f:
            def visit(name, obj):
                if not isinstance(obj, h5py.Dataset) or name.rsplit("/", 1)[-1].startswith("#"):
                    return
                if obj.dtype.names:  # a table: its fields
                    data = obj[()]
                    for fld in obj.dtype.names:
                        cols[f"{name}/{fld}"] = data[fld]
                    return
                data = obj[()]
                if np.ndim(data) == 2 and 1 not in np.shape(data):
                    matrices.append((name, data))
                else:
                    cols[name] = data
            f.visititems(visit)
    except OSError as exc:
        raise DataError(f"{path}: not a readable HDF5 file ({' '.join(str(exc).split())})") from None
    if not cols and len(matrices) == 1:
        return _from_matrix(matrices[0][1], path, options)
    if not cols:
        raise DataError(f"{path}: no datasets to read time, x, y from (set data.columns to their paths)")
    return _from_named(cols, path, "datasets", options, leaf=True)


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


__all__ = ["SUPPORTED", "TIME_UNITS", "UNITS", "ReadOptions", "load_file", "infer_ts", "load_folder"]

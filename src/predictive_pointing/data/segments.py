"""The canonical segment format that every stage after ``prepare`` reads.

A prepared dataset is a folder holding ``index.csv`` and ``segments/<segment_id>.npz``.
Each ``.npz`` holds ``t`` (seconds since the segment's first sample, float64), ``x`` and
``y`` (beam-centre position, float64, in the index's ``units``). The index has one row per
segment with the columns of :data:`INDEX_COLUMNS`; exactly one row has role ``train``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataError
from ..io import atomic_path, write_npz

#: Columns of ``index.csv``, in order.
#: ``novel_line_hz`` is ground truth of the synthetic twin (frequency of an injected line
#: absent from training, empty when none); it is empty for real data.
INDEX_COLUMNS = [
    "segment_id",
    "file",
    "start_time",
    "n_samples",
    "ts_s",
    "duration_s",
    "role",
    "source",
    "provenance",
    "units",
    "novel_line_hz",
]

ROLES = ("train", "test")


@dataclass(frozen=True, eq=False)
class Segment:
    """One uniformly sampled recording of both axes.

    Attributes
    ----------
    segment_id : str
        Stable identifier, also the file stem (letters, digits, ``_``, ``-``).
    xy : ndarray, shape (2, n)
        Beam-centre position, row 0 is x, row 1 is y.
    ts : float
        Sample period in seconds, inferred from the timestamps.
    start_time : str
        ISO 8601 time of the first sample.
    role, source, provenance, units : str
        Train or test; data source; where it came from (file name, URL, generator and seed);
        position units.
    novel_line_hz : float
        Synthetic ground truth: frequency of a line absent from training, NaN when none.
    filled : ndarray of bool, shape (n,), or None
        Frames the loader inserted for dropped ones (``data.gaps``); None: every frame was recorded.
        Saved in the segment file; the metrics count filled frames like recorded ones (at most
        ``data.gaps.max_frames`` per recording), ``data/summary.csv`` counts them.
    """

    segment_id: str
    xy: np.ndarray
    ts: float
    start_time: str
    role: str = "test"
    source: str = "local"
    provenance: str = ""
    units: str = "px"
    novel_line_hz: float = float("nan")
    filled: np.ndarray | None = field(default=None, compare=False)
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def n_samples(self) -> int:
        return int(self.xy.shape[1])

    @property
    def t(self) -> np.ndarray:
        """Seconds since the first sample."""
        return np.arange(self.n_samples) * self.ts

    @property
    def duration_s(self) -> float:
        return self.n_samples * self.ts

    def index_row(self, file: str) -> dict:
        return {
            "segment_id": self.segment_id,
            "file": file,
            "start_time": self.start_time,
            "n_samples": self.n_samples,
            "ts_s": self.ts,
            "duration_s": self.duration_s,
            "role": self.role,
            "source": self.source,
            "provenance": self.provenance,
            "units": self.units,
            "novel_line_hz": self.novel_line_hz,
        }


def write_segment(folder: str | os.PathLike, seg: Segment) -> str:
    """Write ``seg`` to ``folder/segments/<id>.npz`` atomically; return the relative file name."""
    rel = f"segments/{seg.segment_id}.npz"
    extra = {} if seg.filled is None else {"filled": np.asarray(seg.filled, dtype=bool)}
    write_npz(Path(folder) / rel, t=seg.t, x=seg.xy[0], y=seg.xy[1], **extra)
    return rel


def write_index(folder: str | os.PathLike, rows: list[dict]) -> Path:
    """Write ``folder/index.csv`` atomically after checking it is a valid index."""
    frame = pd.DataFrame(rows, columns=INDEX_COLUMNS)
    _check_index(frame, Path(folder) / "index.csv")
    path = Path(folder) / "index.csv"
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)
    return path


def read_index(path: str | os.PathLike) -> pd.DataFrame:
    """Read and check an ``index.csv``; file paths are resolved against its folder."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: segment index not found (run the prepare stage first)")
    frame = pd.read_csv(path, dtype={"segment_id": str, "file": str})
    _check_index(frame, path)
    frame["path"] = [str(path.parent / f) for f in frame["file"]]
    return frame


def read_segment(path: str | os.PathLike, row: pd.Series | dict | None = None) -> Segment:
    """Read one ``.npz`` segment; ``row`` (from :func:`read_index`) supplies its metadata."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            t, x, y = z["t"], z["x"], z["y"]
            filled = np.asarray(z["filled"], dtype=bool) if "filled" in z.files else None
    except (OSError, KeyError, ValueError) as exc:
        raise DataError(f"{path}: not a segment file with arrays t, x, y ({exc})") from None
    row = dict(row) if row is not None else {}
    ts = float(row.get("ts_s", np.median(np.diff(t)) if len(t) > 1 else np.nan))
    nov = row.get("novel_line_hz", np.nan)
    return Segment(
        segment_id=str(row.get("segment_id", path.stem)),
        xy=np.vstack([x, y]).astype(np.float64),
        ts=ts,
        start_time=str(row.get("start_time", "")),
        role=str(row.get("role", "test")),
        source=str(row.get("source", "")),
        provenance=str(row.get("provenance", "")),
        units=str(row.get("units", "")),
        novel_line_hz=float(nov) if pd.notna(nov) and nov != "" else float("nan"),
        filled=filled,
    )


def load_role(index: pd.DataFrame, role: str) -> list[Segment]:
    """All segments of one role, in index order."""
    return [read_segment(r["path"], r) for _, r in index[index["role"] == role].iterrows()]


def train_segment(index: pd.DataFrame) -> Segment:
    """The single training segment."""
    return load_role(index, "train")[0]


def _check_index(frame: pd.DataFrame, path: Path) -> None:
    missing = [c for c in INDEX_COLUMNS if c not in frame.columns]
    if missing:
        raise DataError(f"{path}: index lacks column(s) {', '.join(missing)}")
    if frame.empty:
        raise DataError(f"{path}: index has no segments")
    bad_roles = sorted(set(frame["role"]) - set(ROLES))
    if bad_roles:
        raise DataError(f"{path}: column 'role' has {bad_roles}, expected train or test")
    n_train = int((frame["role"] == "train").sum())
    if n_train != 1:
        raise DataError(f"{path}: expected exactly one segment with role 'train', found {n_train}")
    if frame["segment_id"].duplicated().any():
        dup = frame["segment_id"][frame["segment_id"].duplicated()].iloc[0]
        raise DataError(f"{path}: segment_id {dup!r} appears more than once")

"""What the adaptation did, per segment: ``tables/adaptation_events.csv`` (issue 18).

From the per-segment event tables ``simulate/events/<id>.csv`` (written by the simulate stage,
one row per event of every time-varying controller), one row per test segment, controller and
axis with:

* ``accepted_refits``, ``rejected_refits``, ``bounded_refits``: the safe refits' outcome
  (control/safe_refit.py: a rejected refit failed validation on its held-out targets and
  the filter in use stayed; a bounded one was scaled into the trust region), from the
  controllers' ``refits`` summary rows;
* ``max_condition``: the worst (pivot-estimated) condition number of a refit's covariance
  (``inf``: numerically singular; the conditioning ridge then acted);
* ``guard_trips``: the supervisor's per-sample guard handing the mirror to the PID;
* ``switches``: the supervisor's windowed switches (either way).

A controller that logged nothing on a segment has no row there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .errors import DataError

COLUMNS = ["segment_id", "controller", "axis", "accepted_refits", "rejected_refits", "bounded_refits",
           "max_condition", "guard_trips", "switches"]


def load_events(index_df: pd.DataFrame, sim_dir: str | Path, role: str = "test") -> pd.DataFrame:
    """Concatenate ``sim_dir/events/<id>.csv`` of the index's segments of ``role``. A missing file
    counts as no events (results simulated before the events existed); an unreadable one is an error."""
    frames = []
    for sid in index_df.loc[index_df["role"] == role, "segment_id"]:
        path = Path(sim_dir) / "events" / f"{sid}.csv"
        if not path.is_file():
            continue
        try:
            frame = pd.read_csv(path, dtype={"segment_id": str, "controller": str, "axis": str, "event": str})
        except (pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise DataError(f"{path}: unreadable events table ({exc})") from None
        if len(frame) and not {"controller", "axis", "event"} <= set(frame.columns):
            raise DataError(f"{path}: expected columns controller, axis and event")
        if len(frame):
            frame["segment_id"] = str(sid)
            frames.append(frame)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["segment_id", "controller",
                                                                                       "axis", "event"])


def summarise(events: pd.DataFrame) -> pd.DataFrame:
    """The table of the module docstring from an events table (columns ``segment_id, controller,
    axis, event`` and, for the ``refits`` rows, ``accepted, rejected, bounded, condition``)."""
    if events is None or not len(events):
        return pd.DataFrame(columns=COLUMNS)
    ev = events.copy()
    ev["axis"] = ev["axis"].astype(str)
    rows = []
    for (sid, ctrl, axis), g in ev.groupby(["segment_id", "controller", "axis"], sort=False):
        summary = g[g["event"] == "refits"]

        def total(col):
            return int(pd.to_numeric(summary[col], errors="coerce").fillna(0).sum()) if col in summary else 0

        cond = pd.to_numeric(summary["condition"], errors="coerce") if "condition" in summary else pd.Series([], dtype=float)
        rows.append({"segment_id": sid, "controller": ctrl, "axis": axis,
                     "accepted_refits": total("accepted"), "rejected_refits": total("rejected"),
                     "bounded_refits": total("bounded"),
                     "max_condition": float(cond.max()) if cond.notna().any() else np.nan,
                     "guard_trips": int((g["event"] == "guard trip").sum()),
                     "switches": int((g["event"] == "switch").sum())})
    return pd.DataFrame(rows, columns=COLUMNS)


def adaptation_table(index_df: pd.DataFrame, sim_dir: str | Path) -> pd.DataFrame:
    """``tables/adaptation_events.csv`` of the index's test segments."""
    return summarise(load_events(index_df, sim_dir))

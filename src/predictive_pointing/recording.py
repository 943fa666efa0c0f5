"""Rerun recordings: one ``.rrd`` per segment (signals, residuals, mirrors, forecasts) and
an overview of the per-segment gains over the whole test.

Each file uses its own :class:`rerun.RecordingStream` (never the global one), is logged
column-wise with ``send_columns`` on a ``time`` duration timeline (seconds), carries a
default blueprint, and is written atomically (temporary sibling, then rename). Values are
float32 and decimated so that a file stays well under 100 MB; non-finite samples (the
forecasters' warm-up) are left out rather than logged as NaN.

Recording ids are ``<dataset>/<run>/<what>`` (:func:`recording_id`): the viewer merges
every file that shares an application and recording id into one recording, so the ids
of two datasets (say ``quick`` and ``synthetic``), or of two runs of the same dataset,
must differ, or the overviews of both would show as one.
"""

from __future__ import annotations

import os
import re
import uuid
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .config import schema_default
from .figures.style import COLORS, LABELS
from .io import atomic_path

APP_ID = "predictive-pointing"
AXES = ("x", "y")
TIMELINE = "time"
#: budget for the logged samples of one file; a logged sample costs about 20 bytes on disk
#: (float32 value, int64 time stamp, chunk overhead; measured with rerun 0.41)
MAX_BYTES = 80e6


def new_run_id() -> str:
    """A fresh id for one run of the record stage: UTC time and 8 random hex digits."""
    return f"{datetime.now(timezone.utc):%Y%m%dT%H%M%SZ}-{uuid.uuid4().hex[:8]}"


def recording_id(dataset: str, run_id: str, what: str) -> str:
    """``<dataset>/<run_id>/<what>`` with characters other than ``[A-Za-z0-9._-]`` made ``_``."""
    parts = [re.sub(r"[^A-Za-z0-9._-]", "_", str(p)) or "_" for p in (dataset or "dataset", run_id, what)]
    return "/".join(parts)


def _rgb(name: str) -> list[int]:
    h = COLORS.get(name, "#444444").lstrip("#")
    return [int(h[i:i + 2], 16) for i in (0, 2, 4)]


def _series_line(rec, entity: str, name: str, label: str | None = None, width: float = 1.0) -> None:
    import rerun as rr

    rec.log(entity, rr.SeriesLines(colors=[_rgb(name)], names=[label or LABELS.get(name, name)],
                                   widths=[width]), static=True)


def _send(rec, entity: str, t: np.ndarray, values: np.ndarray) -> int:
    """Log finite ``values`` at times ``t`` (seconds) column-wise; return the row count."""
    import rerun as rr

    values = np.asarray(values, dtype=np.float32)
    ok = np.isfinite(values)
    if not ok.any():
        return 0
    rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t)[ok])],
                     columns=rr.Scalars.columns(scalars=values[ok]))
    return int(ok.sum())


def _send_events(rec, events) -> int:
    """Each row of ``events`` (``time_s``, ``event``, other columns) as a text log at its time."""
    import rerun as rr

    t = np.asarray(events["time_s"], dtype=float)
    skip = {"segment_id", "time_s"}
    text = [", ".join(f"{k}={v}" for k, v in row.items() if k not in skip and str(v) != "nan")
            for row in events.to_dict("records")]
    kinds = events["event"].astype(str).tolist()
    rec.send_columns("/events", indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=rr.TextLog.columns(text=text, level=[EVENT_LEVELS.get(e, "INFO") for e in kinds]))
    return len(text)


#: text-log levels of the adaptation's events (issue 18): a refused refit warns, a guard trip is an error
EVENT_LEVELS = {"rejected refit": "WARN", "guard trip": "ERROR"}
#: events counted over time under ``/adaptation/<controller>/<event>`` (a step per event)
COUNTED_EVENTS = ("rejected refit", "guard trip", "switch")


def _send_event_counts(rec, events) -> dict:
    """Cumulative counts of :data:`COUNTED_EVENTS` per controller as time series; ``{entity: rows}``."""
    rows = {}
    if "controller" not in events:
        return rows
    for (ctrl, kind), g in events[events["event"].isin(COUNTED_EVENTS)].groupby(["controller", "event"]):
        t = np.sort(np.asarray(g["time_s"], dtype=float))
        ent = f"/adaptation/{ctrl}/{kind.replace(' ', '_')}"
        _series_line(rec, ent, str(ctrl), f"{ctrl}: {kind}s")
        rows[ent] = _send(rec, ent, t, np.arange(1, len(t) + 1, dtype=float))
    return rows


def _new_stream(recording_id: str):
    """A private stream for one file (the global recording is never touched)."""
    import rerun as rr

    return rr.RecordingStream(APP_ID, recording_id=recording_id, make_default=False,
                              make_thread_default=False)


def _finish(rec, name: str, synthetic: bool, properties: dict, text: str) -> None:
    import rerun as rr

    rec.send_recording_name(name + (" (SYNTHETIC)" if synthetic else ""))
    rec.send_property("pointing", rr.AnyValues(synthetic=bool(synthetic),
                                               data="SYNTHETIC" if synthetic else "measured",
                                               **properties))
    banner = "# SYNTHETIC DATA (PHELIX twin)\n\n" if synthetic else ""
    rec.log("/info", rr.TextDocument(banner + text, media_type=rr.MediaType.MARKDOWN), static=True)


def effective_decimation(n: int, n_series: int, decimate: int, max_bytes: float = MAX_BYTES) -> int:
    """``decimate``, raised as needed so ``n_series`` series of ``n`` samples fit ``max_bytes``."""
    decimate = max(1, int(decimate))
    per_sample = 20.0 * n_series
    need = int(np.ceil(per_sample * n / max_bytes)) if n_series else 1
    return max(decimate, need)


def record_segment(path: str | os.PathLike, segment_id: str, ts: float, raw, residuals: dict,
                   mirrors: dict, forecasts: dict, decimate: int = schema_default("record.decimate"),
                   synthetic: bool = True,
                   truth=None, role: str = "", title: str = "", dataset: str = "",
                   run_id: str | None = None, extras: dict | None = None, events=None) -> dict:
    """Write one segment's recording to ``path``; return ``{entity: rows}`` logged.

    Its recording id is :func:`recording_id` ``(dataset, run_id, "segment-<id>")``; a
    fresh ``run_id`` (:func:`new_run_id`) is drawn when none is given.

    ``raw`` (2, n) is the recorded signal, ``residuals[c]`` / ``mirrors[c]`` the residual
    and mirror position of controller ``c``, ``forecasts[p]`` (2, n) predictor ``p``'s
    estimate of ``truth[:, k]`` (default: ``raw``). Entities: ``/<axis>/raw``,
    ``/<axis>/residual/<c>``, ``/<axis>/mirror/<c>``, ``/<axis>/forecast/<p>``,
    ``/<axis>/truth`` and ``/info``. ``extras[name]`` (2, n): what a time-varying controller
    reports per sample (e.g. ``supervised_active``, the supervisor's share of the learned
    controller) under ``/<axis>/extra/<name>``; ``events``: a table with ``time_s`` and
    ``event`` (and ``controller``, ``axis``, ...; the simulate stage's events) as text logs
    under ``/events``, one per switch or update.
    """
    import rerun.blueprint as rrb

    raw = np.asarray(raw, dtype=np.float64)
    if raw.ndim != 2 or raw.shape[0] != 2:
        raise ValueError(f"raw: expected shape (2, n), got {raw.shape}")
    n = raw.shape[1]
    truth = raw if truth is None else np.asarray(truth, dtype=np.float64)
    extras = dict(extras or {})
    n_series = 2 * (2 + len(residuals) + len(mirrors) + len(forecasts) + len(extras))
    step = effective_decimation(n, n_series, decimate)
    k = np.arange(0, n, step)
    t = k * float(ts)
    rows: dict[str, int] = {}
    rec = _new_stream(recording_id(dataset, run_id or new_run_id(), f"segment-{segment_id}"))
    views = []
    for i, axis in enumerate(AXES):
        base = f"/{axis}"
        _series_line(rec, f"{base}/raw", "raw", width=0.8)
        rows[f"{base}/raw"] = _send(rec, f"{base}/raw", t, raw[i, k])
        _series_line(rec, f"{base}/truth", "raw", "truth (recorded)")
        rows[f"{base}/truth"] = _send(rec, f"{base}/truth", t, truth[i, k])
        for group, data in (("residual", residuals), ("mirror", mirrors), ("forecast", forecasts), ("extra", extras)):
            for name, arr in data.items():
                ent = f"{base}/{group}/{name}"
                _series_line(rec, ent, name, f"{group}: {LABELS.get(name, name)}")
                rows[ent] = _send(rec, ent, t, np.asarray(arr)[i, k])
        views.append(rrb.Horizontal(
            rrb.TimeSeriesView(origin=base, contents=[f"{base}/raw", f"{base}/residual/**"],
                               name=f"{axis}: raw vs controllers (residual)"),
            rrb.TimeSeriesView(origin=base, contents=[f"{base}/truth", f"{base}/forecast/**"],
                               name=f"{axis}: forecast vs truth"),
        ))
    mirror_views = [rrb.TimeSeriesView(origin=f"/{a}/mirror", name=f"{a}: mirror commands") for a in AXES]
    tabs = [rrb.Vertical(*views, name="signals"), rrb.Horizontal(*mirror_views, name="mirror commands")]
    if extras:
        tabs.append(rrb.Horizontal(*[rrb.TimeSeriesView(origin=f"/{a}/extra", name=f"{a}: controller state")
                                     for a in AXES], name="controller state"))
    if events is not None and len(events):
        rows["/events"] = _send_events(rec, events)
        tabs.append(rrb.TextLogView(origin="/events", name="switches and updates"))
        counts = _send_event_counts(rec, events)
        if counts:
            rows.update(counts)
            tabs.append(rrb.TimeSeriesView(origin="/adaptation", name="adaptation: rejected refits, guard trips, switches"))
    blueprint = rrb.Blueprint(
        rrb.Tabs(
            *tabs,
            rrb.TextDocumentView(origin="/info", name="about"),
        ),
        collapse_panels=False,
    )
    text = (f"Segment **{segment_id}** {('(' + role + ')') if role else ''} {title}\n\n"
            f"Ts = {ts * 1e3:.4g} ms, every {step}-th sample logged ({n} samples in the segment). "
            "Residual = recorded signal − mirror position; forecasts are drawn against the "
            "recorded (true) position; warm-up samples without a forecast are absent.")
    _finish(rec, _title(dataset, f"segment {segment_id}"), synthetic,
            {"segment_id": str(segment_id), "ts_s": float(ts), "decimate": int(step), "role": role,
             "dataset": str(dataset)}, text)
    _save(rec, path, blueprint)
    return rows


def record_overview(path: str | os.PathLike, segments_df, failures_df=None, synthetic: bool = True,
                    controllers: tuple[str, ...] = ("traditional", "patchmlp"), dataset: str = "",
                    run_id: str | None = None) -> dict:
    """Per-segment gains (RMS, P2V, FWHM; x, y) over the test, as ``/gains/<metric>/<axis>/<c>``
    against a ``time`` timeline (time since training); degraded segments marked at
    ``/degraded/<metric>/<axis>``. Returns ``{entity: rows}``. Recording id:
    :func:`recording_id` ``(dataset, run_id, "overview")`` (a fresh run id when none is given)."""
    import rerun as rr
    import rerun.blueprint as rrb

    seg = segments_df.copy()
    seg["segment_id"] = seg["segment_id"].astype(str)
    rows: dict[str, int] = {}
    rec = _new_stream(recording_id(dataset, run_id or new_run_id(), "overview"))
    bad = set()
    if failures_df is not None and len(failures_df) and "degraded" in failures_df:
        mask = failures_df["degraded"].astype(str).str.strip().str.lower().isin(["true", "1", "1.0"])
        bad = set(failures_df.loc[mask, "segment_id"].astype(str))
    views = []
    for metric in ("rms", "p2v", "fwhm"):
        row_views = []
        for axis in AXES:
            sub = seg[seg["axis"] == axis]
            wide = sub.pivot_table(index=["segment_id", "hours"], columns="controller",
                                   values=f"g_{metric}").reset_index().sort_values("hours")
            t = wide["hours"].to_numpy(dtype=float) * 3600.0
            for c in controllers:
                if c in wide:
                    ent = f"/gains/{metric}/{axis}/{c}"
                    _series_line(rec, ent, c)
                    rows[ent] = _send(rec, ent, t, wide[c].to_numpy())
            pred = controllers[-1]
            if pred in wide and bad:
                m = wide["segment_id"].isin(bad).to_numpy()
                if m.any():
                    ent = f"/degraded/{metric}/{axis}"
                    rec.log(ent, rr.SeriesPoints(colors=[[214, 39, 40]], names=["failure segment"],
                                                 markers=["circle"], marker_sizes=[6.0]), static=True)
                    rows[ent] = _send(rec, ent, t[m], wide[pred].to_numpy()[m])
            row_views.append(rrb.TimeSeriesView(
                origin="/", contents=[f"/gains/{metric}/{axis}/**", f"/degraded/{metric}/{axis}"],
                name=f"G_{metric.upper()} {axis}"))
        views.append(rrb.Horizontal(*row_views))
    blueprint = rrb.Blueprint(rrb.Vertical(*views), collapse_panels=False)
    text = ("Per-segment gains G = metric(compensated) / metric(uncontrolled), smaller is better, "
            "against the time since the training segment. "
            + (f"Failure segments (all three metrics worse): {', '.join(sorted(bad))}." if bad
               else "No failure segment."))
    _finish(rec, _title(dataset, "overview"), synthetic,
            {"n_segments": int(seg["segment_id"].nunique()), "dataset": str(dataset)}, text)
    _save(rec, path, blueprint)
    return rows


def _title(dataset: str, what: str) -> str:
    """The name the viewer lists: ``<dataset>: <what>`` (just ``what`` without a dataset)."""
    return f"{dataset}: {what}" if dataset else what


def _save(rec, path: str | os.PathLike, blueprint) -> None:
    """Replay ``rec``'s buffered data into ``path`` atomically, with ``blueprint`` as default."""
    path = Path(path)
    with atomic_path(path, suffix=".rrd") as tmp:
        rec.save(tmp, default_blueprint=blueprint)
        rec.flush()
        rec.disconnect()

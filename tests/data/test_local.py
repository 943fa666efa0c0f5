"""Local recordings: every format, every bad input, folder ordering and ids."""

from __future__ import annotations

import os

import numpy as np
import pytest

from predictive_pointing.data.local import ReadOptions, infer_ts, load_file, load_folder
from predictive_pointing.errors import DataError

from schema_defaults import assert_schema_defaults  # noqa: E402 (tests/helpers)

TS = 0.000244
N = 40


def _series(n=N, t0=0.0):
    t = t0 + np.arange(n) * TS
    x = np.sin(np.arange(n) * 0.3)
    y = np.cos(np.arange(n) * 0.2) + 5.0
    return t, x, y


def _text(path, header=None, sep=",", n=N, t0=0.0, rows=None, pre=""):
    t, x, y = _series(n, t0)
    lines = [pre] if pre else []
    if header:
        lines.append(sep.join(header))
    lines += rows if rows is not None else [sep.join(f"{v!r}" for v in r) for r in zip(t.tolist(), x.tolist(), y.tolist())]
    path.write_text("\n".join(lines) + "\n")
    return path


def _check(t, xy, n=N, t0=0.0):
    et, ex, ey = _series(n, t0)
    assert t.dtype == np.float64 and xy.dtype == np.float64 and xy.shape == (2, n)
    np.testing.assert_allclose(t, et, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(xy[0], ex)
    np.testing.assert_array_equal(xy[1], ey)


@pytest.mark.parametrize(
    "name,header,sep",
    [
        ("a.csv", ["t", "x", "y"], ","),
        ("a.csv", None, ","),
        ("a.tsv", ["Time", "X", "Y"], "\t"),
        ("a.txt", ["timestamp", "x_pos", "y_pos"], " "),
        ("a.txt", None, "   "),
        ("a.dat", ["time_s", "cx", "cy"], ";"),
        ("a.csv", ["time [s]", "X (px)", "Y (px)"], ", "),
    ],
)
def test_text_formats(tmp_path, name, header, sep):
    t, xy = load_file(_text(tmp_path / name, header, sep))
    _check(t, xy)


def test_header_order_extra_columns_and_comments(tmp_path):
    t, x, y = _series()
    rows = [f"{b!r},{a!r},7,{c!r}" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())]
    path = tmp_path / "r.csv"
    path.write_text("# PHELIX MAS export\n\n" + "x,time,intensity,y\n" + "\n".join(rows[:5]) + "\n# pause marker\n"
                    + "\n".join(rows[5:]) + "\n")
    _check(*load_file(path))


def test_no_header_extra_columns(tmp_path):
    t, x, y = _series()
    path = tmp_path / "r.txt"
    path.write_text("\n".join(f"{a!r} {b!r} {c!r} 1 2" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())))
    _check(*load_file(path))


def test_time_in_milliseconds(tmp_path):
    t, x, y = _series()
    path = tmp_path / "r.csv"
    path.write_text("t_ms,x,y\n" + "\n".join(f"{a * 1e3!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())))
    _check(*load_file(path))


def test_numpy_formats(tmp_path):
    t, x, y = _series()
    np.save(tmp_path / "rows.npy", np.column_stack([t, x, y]))
    np.save(tmp_path / "cols.npy", np.vstack([t, x, y]).astype(np.float32).astype(np.float64))
    np.savez(tmp_path / "a.npz", t=t, x=x, y=y)
    np.savez(tmp_path / "b.npz", time=t, x=x, y=y, other=np.zeros(3))
    rec = np.zeros(N, dtype=[("time", "f8"), ("x", "f8"), ("y", "f8")])
    rec["time"], rec["x"], rec["y"] = t, x, y
    np.save(tmp_path / "s.npy", rec)
    for name in ["rows.npy", "a.npz", "b.npz", "s.npy"]:
        _check(*load_file(tmp_path / name))
    tt, xy = load_file(tmp_path / "cols.npy")
    assert xy.shape == (2, N)


def _bad(path, *parts, **kw):
    with pytest.raises(DataError) as err:
        load_file(path, **kw)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg, msg
    for p in parts:
        assert p in msg, msg
    return msg


def test_empty_and_header_only(tmp_path):
    (tmp_path / "e.csv").write_text("")
    _bad(tmp_path / "e.csv", "empty")
    (tmp_path / "c.csv").write_text("# only a comment\n\n")
    _bad(tmp_path / "c.csv", "empty")
    (tmp_path / "h.csv").write_text("t,x,y\n")
    _bad(tmp_path / "h.csv", "no data rows")


def test_missing_columns(tmp_path):
    _bad(_text(tmp_path / "a.csv", ["t", "x", "intensity"]), "missing column", "y")
    rows = ["0,1", "0.000244,2"]
    _bad(_text(tmp_path / "b.csv", rows=rows), "missing columns")
    np.savez(tmp_path / "c.npz", t=np.arange(3.0), x=np.arange(3.0))
    _bad(tmp_path / "c.npz", "missing column", "y")
    np.save(tmp_path / "d.npy", np.zeros((10, 2)))
    _bad(tmp_path / "d.npy", "missing columns")


def test_non_numeric_names_the_line(tmp_path):
    t, x, y = _series(5)
    rows = [f"{a},{b},{c}" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())]
    rows[3] = f"{t[3]},oops,{y[3]}"
    _bad(_text(tmp_path / "a.csv", ["t", "x", "y"], rows=rows, pre="# comment"), "non-numeric", "'oops'", "line 6")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", ""])
def test_non_finite_names_the_first_bad_row(tmp_path, value):
    t, x, y = _series(6)
    rows = [f"{a},{b},{c}" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())]
    rows[2] = f"{t[2]},{x[2]},{value}"
    rows[4] = f"{t[4]},nan,{y[4]}"
    _bad(_text(tmp_path / "a.csv", ["t", "x", "y"], rows=rows), "non-finite", "'y'", "line 4", "2 bad row")


def test_non_finite_in_npy(tmp_path):
    a = np.column_stack(_series())
    a[7, 0] = np.inf
    np.save(tmp_path / "a.npy", a)
    _bad(tmp_path / "a.npy", "non-finite", "'time'", "sample 7")


def test_time_backwards_and_repeated(tmp_path):
    t, x, y = _series(6)
    t[4] = t[2]
    rows = [f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())]
    _bad(_text(tmp_path / "a.csv", rows=rows), "backwards", "line 5")
    t, x, y = _series(6)
    t[3] = t[2]
    rows = [f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())]
    _bad(_text(tmp_path / "b.csv", rows=rows), "repeats", "line 4")


def test_too_short_says_how_many(tmp_path):
    _bad(_text(tmp_path / "a.csv", n=10), "too short", "10 sample", "at least 2005", min_samples=2005)


def test_unsupported_extension_and_bad_npy(tmp_path):
    (tmp_path / "a.xlsx").write_bytes(b"PK")
    _bad(tmp_path / "a.xlsx", "unsupported")
    (tmp_path / "b.npy").write_bytes(b"not numpy")
    _bad(tmp_path / "b.npy", "npy")
    _bad(tmp_path / "none.csv", "not found")


def test_infer_ts_known_answer_and_tolerance():
    t = 1.7e9 + np.arange(2000) * TS  # epoch seconds: float rounding ~0.2 % per spacing
    assert infer_ts(t, "f.csv") == pytest.approx(TS, rel=1e-3)
    jitter = np.arange(100) * 0.001 + np.where(np.arange(100) % 2, 0.000005, 0.0)  # 1 % of spacing
    assert infer_ts(jitter, "f.csv", rtol=0.011) == pytest.approx(0.001, rel=0.01)


def test_infer_ts_gap_and_non_uniform():
    t = np.arange(100) * 0.001
    t[60:] += 0.004  # 4 samples missing after sample 59
    with pytest.raises(DataError, match=r"f\.csv: gap of 0\.005 s \(5\.0 Ts.*after t = 0\.059.*sample 59"):
        infer_ts(t, "f.csv")
    t = np.arange(100) * 0.001
    t[50:] += 0.0003
    with pytest.raises(DataError, match=r"f\.csv: non-uniform sampling.*sample 49"):
        infer_ts(t, "f.csv")
    with pytest.raises(DataError, match="at least 2"):
        infer_ts(np.array([0.0]), "f.csv")


def test_gap_in_a_file_is_refused_with_gaps_refuse(tmp_path):
    t, x, y = _series()
    t[20:] += 3 * TS
    (tmp_path / "g.csv").write_text("\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), x.tolist(), y.tolist())))
    with pytest.raises(DataError, match=r"g\.csv: 3 dropped frame\(s\) in 1 gap\(s\).*data\.gaps\.mode is refuse"):
        load_folder(tmp_path, min_samples=10, options=ReadOptions(gaps={"mode": "refuse"}))
    seg, = load_folder(tmp_path, min_samples=10)  # the default fills up to 5 frames
    assert seg.n_samples == N + 3 and seg.filled.sum() == 3


def _minute_with_drops(path, drops, seed=0):
    """A minute at Ts with ``drops`` frames removed (one gap of 3 where drops == 3, else scattered)."""
    n = int(round(60.0 / TS))
    t = np.arange(n) * TS
    rng = np.random.default_rng(seed)
    x, y = np.sin(2 * np.pi * 7 * t) + 0.01 * rng.normal(size=n), np.cos(2 * np.pi * 11 * t)
    if drops == 3:
        gone = np.arange(100000, 100003)
    else:
        gone = np.sort(rng.choice(np.arange(10, n - 10), size=drops, replace=False))
    keep = np.setdiff1d(np.arange(n), gone)
    np.savez(path, t=t[keep], x=x[keep], y=y[keep])
    return t, x, y, gone


@pytest.mark.parametrize("drops", [1, 3])
def test_a_minute_with_dropped_frames_loads_filled_with_its_mask(tmp_path, drops):
    from predictive_pointing.data.segments import read_segment, write_segment
    from predictive_pointing.data.statistics import summary_row

    (tmp_path / "rec").mkdir()
    t, x, y, gone = _minute_with_drops(tmp_path / "rec" / "m.npz", drops)
    seg, = load_folder(tmp_path / "rec")
    assert seg.n_samples == t.size and np.isclose(seg.ts, TS, rtol=1e-9)
    assert np.array_equal(np.nonzero(seg.filled)[0], gone)
    np.testing.assert_allclose(seg.xy[1, gone], y[gone], atol=1e-3)  # linear between the neighbours (curvature ~1e-4)
    back = read_segment(tmp_path / "out" / write_segment(tmp_path / "out", seg))
    assert np.array_equal(back.filled, seg.filled)  # the mask is in the segment file
    assert summary_row(back)["filled_frames"] == drops
    hold, = load_folder(tmp_path / "rec", options=ReadOptions(gaps={"method": "hold"}))
    np.testing.assert_array_equal(hold.xy[:, gone], hold.xy[:, gone - 1])


def test_a_minute_with_50_dropped_frames_is_refused_naming_file_time_length_and_option(tmp_path):
    _minute_with_drops(tmp_path / "m50.npz", 50)
    with pytest.raises(DataError, match=r"m50\.npz: 50 dropped frame\(s\) in \d+ gap\(s\); the longest, \d+ frame\(s\) "
                                         r"\([\d.]+ ms\), after t = [\d.]+ s \(sample \d+\): more than "
                                         r"data\.gaps\.max_frames = 5"):
        load_folder(tmp_path)


def test_unsegmented_recordings_have_no_mask(tmp_path):
    t, x, y = _series()
    np.savez(tmp_path / "a.npz", t=t, x=x, y=y)
    seg, = load_folder(tmp_path, min_samples=10)
    assert seg.filled is None


def test_load_folder_orders_by_absolute_time_and_makes_ids(tmp_path):
    day = 1.7e9
    _text(tmp_path / "run 2.csv", ["t", "x", "y"], t0=day + 600)
    (tmp_path / "sub").mkdir()
    _text(tmp_path / "sub" / "run 1.csv", ["t", "x", "y"], t0=day)
    t, x, y = _series(t0=day + 300)
    np.save(tmp_path / "run_1.npy", np.column_stack([t, x, y]))
    (tmp_path / "manifest.json").write_text("{}")  # ignored: not a recording
    (tmp_path / ".partial.csv").write_text("junk")  # ignored: hidden
    before = sorted(os.listdir(tmp_path))
    segs = load_folder(tmp_path, train_segment=1, min_samples=10, source="rodare", provenance_prefix="rodare:4034/")
    assert [s.segment_id for s in segs] == ["run_1", "run_1_2", "run_2"]
    assert [s.provenance for s in segs] == ["rodare:4034/sub/run 1.csv", "rodare:4034/run_1.npy", "rodare:4034/run 2.csv"]
    assert [s.role for s in segs] == ["test", "train", "test"]
    assert segs[0].start_time == "2023-11-14T22:13:20.000+00:00"
    assert segs[2].start_time == "2023-11-14T22:23:20.000+00:00"
    for s in segs:
        assert s.ts == pytest.approx(TS, rel=1e-3) and s.source == "rodare" and s.units == "px"
        np.testing.assert_array_equal(s.xy[0], _series()[1])
        np.testing.assert_allclose(s.t, np.arange(N) * s.ts)
    assert sorted(os.listdir(tmp_path)) == before  # nothing written


def test_load_folder_relative_time_uses_mtime(tmp_path):
    for name, mtime in [("a.csv", 3000.0), ("b.csv", 1000.0), ("c.csv", 2000.0)]:
        _text(tmp_path / name)
        os.utime(tmp_path / name, (mtime, mtime))
    segs = load_folder(tmp_path, min_samples=10)
    assert [s.segment_id for s in segs] == ["b", "c", "a"]
    assert [s.role for s in segs] == ["train", "test", "test"]
    assert segs[0].start_time == "1970-01-01T00:16:40.000+00:00"


def test_load_folder_errors(tmp_path):
    with pytest.raises(DataError, match="no recordings"):
        load_folder(tmp_path)
    with pytest.raises(DataError, match="not found"):
        load_folder(tmp_path / "missing")
    _text(tmp_path / "a.csv")
    with pytest.raises(DataError, match="train_segment 1 is out of range.*1 recording"):
        load_folder(tmp_path, train_segment=1, min_samples=10)
    with pytest.raises(DataError, match=r"a\.csv: too short.*2005"):
        load_folder(tmp_path)
    assert sorted(os.listdir(tmp_path)) == ["a.csv"]


def test_ragged_rows_name_the_line(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("# export\nt,x,y\n0,1,2\n0.000244,1,2,9\n")
    _bad(path, "same number of columns", "line 4", "expected 3 fields, saw 4")


# ------------------------------------------------------------------ recordings as labs write them
from datetime import datetime, timedelta, timezone  # noqa: E402

from predictive_pointing.data.local import ReadOptions  # noqa: E402

TS_LAB = 1 / 4096  # 244.140625 us: written to the microsecond, the spacings read 244 or 245 us
START = datetime(2024, 5, 13, 10, 15, 0, 244)


def _stamps(n, start=START, fmt="%Y-%m-%d %H:%M:%S.%f"):
    return [(start + timedelta(microseconds=round(k * TS_LAB * 1e6))).strftime(fmt) for k in range(n)]


def _lab(n=N):
    k = np.arange(n)
    return np.round(100 + 3 * np.sin(k * 0.31), 3), np.round(-20 + 2 * np.cos(k * 0.17), 3)


def test_datetime_timestamps_give_ts_and_the_true_start(tmp_path):
    x, y = _lab(3000)
    rows = [f"{s},{a},{b}" for s, a, b in zip(_stamps(3000), x, y)]
    path = tmp_path / "m1.csv"
    path.write_text("timestamp,x,y\n" + "\n".join(rows) + "\n")
    t, xy = load_file(path)
    epoch = START.replace(tzinfo=timezone.utc).timestamp()
    assert t[0] == pytest.approx(epoch, abs=1e-6)
    assert infer_ts(t, path) == pytest.approx(TS_LAB, rel=1e-5)  # mean spacing: not quantised to 244 us
    np.testing.assert_array_equal(xy, np.vstack([x, y]))
    # no header at all, and the date-time as the first field: still data, not a header
    path2 = tmp_path / "m2.csv"
    path2.write_text("\n".join(rows[:100]) + "\n")
    assert load_file(path2)[0][0] == pytest.approx(epoch, abs=1e-6)


def test_datetime_variants(tmp_path):
    x, y = _lab()
    epoch = START.replace(tzinfo=timezone.utc).timestamp()
    # whitespace-separated: the date and the time are two words, one timestamp
    (tmp_path / "a.txt").write_text("time x y\n" + "\n".join(f"{s} {a} {b}" for s, a, b in zip(_stamps(N), x, y)))
    # ISO 8601 with T and an offset: converted to UTC
    iso = _stamps(N, START + timedelta(hours=2), "%Y-%m-%dT%H:%M:%S.%f+02:00")
    (tmp_path / "b.csv").write_text("Time,X,Y\n" + "\n".join(f"{s},{a},{b}" for s, a, b in zip(iso, x, y)))
    # German: dd.mm.yyyy, decimal commas, semicolons
    de = [s.replace(".", ",") for s in _stamps(N, fmt="%d.%m.%Y %H:%M:%S.%f")]
    de = [s[:10].replace(",", ".") + s[10:] for s in de]
    (tmp_path / "c.csv").write_text("Zeit;X;Y\n" + "\n".join(
        f"{s};{str(a).replace('.', ',')};{str(b).replace('.', ',')}" for s, a, b in zip(de, x, y)))
    for name in ("a.txt", "b.csv", "c.csv"):
        t, xy = load_file(tmp_path / name)
        assert t[0] == pytest.approx(epoch, abs=1e-6), name
        assert np.ptp(np.diff(t)) < 2e-6, name
        np.testing.assert_array_equal(xy, np.vstack([x, y]), err_msg=name)


def test_descriptive_and_german_headers_and_decimal_commas(tmp_path):
    x, y = _lab()
    t = np.arange(N) * TS
    (tmp_path / "a.csv").write_text("Time [ms],X centroid [px],Y centroid [px],Intensity [a.u.]\n" + "\n".join(
        f"{float(a) * 1e3!r},{b},{c},7" for a, b, c in zip(t, x, y)))
    (tmp_path / "b.csv").write_text("Zeit [s];X;Y\n" + "\n".join(
        f"{a:.7f};{b};{c}".replace(".", ",") for a, b, c in zip(t, x, y)))
    (tmp_path / "c.txt").write_text("t (us)\tX-Position\tY-Position\tx width\n" + "\n".join(
        f"{a * 1e6:.3f}\t{b}\t{c}\t1.5" for a, b, c in zip(t, x, y)))
    (tmp_path / "d.csv").write_text("\n".join(f"{a:.7f};{b};{c}".replace(".", ",") for a, b, c in zip(t, x, y)))
    for name in ("a.csv", "b.csv", "c.txt", "d.csv"):
        tt, xy = load_file(tmp_path / name)
        np.testing.assert_allclose(tt, t, rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_array_equal(xy, np.vstack([x, y]), err_msg=name)


def test_config_keys_name_what_detection_cannot_guess(tmp_path):
    x, y = _lab()
    t = np.arange(N) * TS
    path = tmp_path / "a.csv"
    path.write_text("Zeitpunkt (Takt);Strahl horizontal;Strahl vertikal\n" + "\n".join(
        f"{round(a * 1e6)};{b};{c}" for a, b, c in zip(t, x, y)))
    msg = _bad(path, "missing column(s) time, x, y", "data.columns.time", "data.columns.x")
    assert "Strahl horizontal" in msg
    opts = ReadOptions(columns={"time": "Zeitpunkt (Takt)", "x": "strahl horizontal", "y": "Strahl vertikal"},
                       time_unit="us")
    tt, xy = load_file(path, options=opts)
    np.testing.assert_allclose(tt, np.round(t * 1e6) * 1e-6, atol=1e-12)
    np.testing.assert_array_equal(xy, np.vstack([x, y]))
    # a name that is not there
    with pytest.raises(DataError, match=r"data\.columns\.x is 'X'.*names none"):
        load_file(path, options=ReadOptions(columns={"time": 0, "x": "X", "y": 2}))
    # header-less: positions; extra columns in front
    path2 = tmp_path / "b.txt"
    path2.write_text("\n".join(f"17 {b} {float(a)!r} {c}" for a, b, c in zip(t, x, y)))
    tt, xy = load_file(path2, options=ReadOptions(columns={"time": 2, "x": 1, "y": 3}))
    np.testing.assert_array_equal(tt, t)
    np.testing.assert_array_equal(xy, np.vstack([x, y]))
    with pytest.raises(DataError, match="no names; give the column's 0-based position"):
        load_file(path2, options=ReadOptions(columns={"time": "t", "x": 1, "y": 3}))
    # ambiguous: say which key settles it
    path3 = tmp_path / "c.csv"
    path3.write_text("t,x_left,x_right,y\n" + "\n".join(f"{float(a)!r},{b},{b},{c}" for a, b, c in zip(t, x, y)))
    _bad(path3, "column x is ambiguous", "x_left", "set data.columns.x")


def test_errors_say_which_key_to_set(tmp_path):
    x, y = _lab(5)
    # decimal commas with commas separating the columns cannot be read, but the hint is there for quoted ones
    path = tmp_path / "a.csv"
    path.write_text("t;x;y\n0.0;1.0;2.0\n0.000244;1,5;2.0\n0.000488;1.0;2.0\n")
    _bad(path, "non-numeric value '1,5'", "line 3", "data.decimal")
    path = tmp_path / "b.csv"
    stamps = _stamps(5, fmt="%m/%d/%Y %H:%M:%S.%f")
    path.write_text("time,x,y\n" + "\n".join(f"{s},{a},{b}" for s, a, b in zip(stamps, x, y)))
    _bad(path, "non-numeric value", "'time'", "line 2", "data.time_format")
    t, xy = load_file(path, options=ReadOptions(time_format="%m/%d/%Y %H:%M:%S.%f"))
    assert t[0] == pytest.approx(START.replace(tzinfo=timezone.utc).timestamp(), abs=1e-6)
    bad = stamps[:3] + ["13/45/2024 10:15:00.000900"] + stamps[4:]
    path.write_text("time,x,y\n" + "\n".join(f"{s},{a},{b}" for s, a, b in zip(bad, x, y)))
    _bad(path, "date-time '13/45/2024", "line 5", "data.time_format", options=ReadOptions(time_format="%m/%d/%Y %H:%M:%S.%f"))
    with pytest.raises(DataError, match="data.decimal is ','"):
        load_file(tmp_path / "b.csv", options=ReadOptions(decimal=","))
    path = tmp_path / "c.csv"
    path.write_text("t,x,y\n0,1,2\n1,1,2\n")
    _bad(path, "data.time_unit is 'datetime'", options=ReadOptions(time_unit="datetime"))


def test_matlab_files(tmp_path):
    from scipy.io import savemat

    x, y = _lab()
    t = np.arange(N) * TS
    savemat(tmp_path / "vars.mat", {"time_ms": (t * 1e3)[:, None], "x": x[:, None], "y": y[None, :], "gain": 3.0})
    savemat(tmp_path / "struct.mat", {"rec": {"Zeit": t, "X": x, "Y": y}})
    savemat(tmp_path / "matrix.mat", {"data": np.column_stack([t, x, y])})
    savemat(tmp_path / "named.mat", {"tt": t, "horiz": x, "vert": y})
    for name in ("vars.mat", "struct.mat", "matrix.mat"):
        tt, xy = load_file(tmp_path / name)
        np.testing.assert_allclose(tt, t, rtol=1e-12, atol=1e-15, err_msg=name)
        np.testing.assert_array_equal(xy, np.vstack([x, y]), err_msg=name)
    _bad(tmp_path / "named.mat", "missing column(s) time, x, y among variables", "data.columns.x")
    tt, xy = load_file(tmp_path / "named.mat", options=ReadOptions(columns={"time": "tt", "x": "horiz", "y": "vert"}))
    np.testing.assert_array_equal(xy, np.vstack([x, y]))
    (tmp_path / "junk.mat").write_bytes(b"MATLAB 5.0 MAT-file, junk" + bytes(200))
    _bad(tmp_path / "junk.mat", "MATLAB")


def test_hdf5_files(tmp_path):
    h5py = pytest.importorskip("h5py")
    x, y = _lab()
    t = np.arange(N) * TS
    with h5py.File(tmp_path / "groups.h5", "w") as f:
        g = f.create_group("beam")
        g["time [s]"], g["x_pos"], g["y_pos"] = t, x, y
        f["meta/intensity"] = np.ones(N)
    table = np.zeros(N, dtype=[("Time", "f8"), ("X", "f8"), ("Y", "f8")])
    table["Time"], table["X"], table["Y"] = t, x, y
    with h5py.File(tmp_path / "table.hdf5", "w") as f:
        f["run/table"] = table
    with h5py.File(tmp_path / "matrix.h5", "w") as f:
        f["data"] = np.vstack([t, x, y])
    with h5py.File(tmp_path / "stamps.h5", "w") as f:
        f["timestamp"] = np.array(_stamps(N), dtype="S")
        f["x"], f["y"] = x, y
    for name in ("groups.h5", "table.hdf5", "matrix.h5"):
        tt, xy = load_file(tmp_path / name)
        np.testing.assert_array_equal(tt, t, err_msg=name)
        np.testing.assert_array_equal(xy, np.vstack([x, y]), err_msg=name)
    tt, _ = load_file(tmp_path / "stamps.h5")
    assert tt[0] == pytest.approx(START.replace(tzinfo=timezone.utc).timestamp(), abs=1e-6)
    tt, xy = load_file(tmp_path / "groups.h5", options=ReadOptions(columns={"time": "beam/time [s]", "x": "x_pos", "y": "y_pos"}))
    np.testing.assert_array_equal(xy, np.vstack([x, y]))
    (tmp_path / "junk.h5").write_bytes(b"not hdf5" * 10)
    _bad(tmp_path / "junk.h5", "not a readable HDF5 file")


def test_load_folder_orders_datetime_recordings_by_their_start(tmp_path):
    x, y = _lab(50)
    for name, minutes in (("b.csv", 0), ("a.csv", 5), ("c.csv", 10)):
        stamps = _stamps(50, START + timedelta(minutes=minutes))
        (tmp_path / name).write_text("time,x,y\n" + "\n".join(f"{s},{a},{b}" for s, a, b in zip(stamps, x, y)))
        os.utime(tmp_path / name, (1000.0 - minutes, 1000.0 - minutes))  # mtimes in the other order
    segs = load_folder(tmp_path, min_samples=10)
    assert [s.segment_id for s in segs] == ["b", "a", "c"]
    assert [s.start_time for s in segs] == ["2024-05-13T10:15:00.000+00:00", "2024-05-13T10:20:00.000+00:00",
                                            "2024-05-13T10:25:00.000+00:00"]
    assert all(s.extra["start_from"] == "timestamps" for s in segs)
    assert segs[0].ts == pytest.approx(TS_LAB, rel=1e-3)


def test_read_options_defaults_are_the_schemas():
    assert_schema_defaults(ReadOptions, {"columns": "data.columns", "time_unit": "data.time_unit",
                                         "time_format": "data.time_format", "decimal": "data.decimal",
                                         "gaps": "data.gaps"})
    assert ReadOptions().column("x") is None

"""A tiny results folder (data, simulate, forecasts, tables, pid.json) for the figure and record tests."""

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pandas as pd

from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.io import write_csv, write_json, write_npz

TS = 0.000244
N = 3000
CONTROLLERS = ["traditional", "persistence", "patchmlp", "oracle", "feedforward"]


def build_tiny_results(root: Path, n: int = N, controllers=CONTROLLERS) -> tuple[Path, Path]:
    """A results folder with every file the figures and record stages read; returns
    ``(results_dir, index_csv)``. Four segments: s0 train, s1-s3 test, s2 degraded.
    ``controllers``: a subset of :data:`CONTROLLERS` (starting with ``traditional``)."""
    CONTROLLERS = list(controllers)
    rng = np.random.default_rng(1)
    t = np.arange(n) * TS
    starts = ["2024-01-01T10:00:00", "2024-01-01T11:00:00", "2024-01-01T12:15:00", "2024-01-01T13:00:00"]
    rows, raws = [], {}
    for i, st in enumerate(starts):
        xy = np.vstack([np.sin(2 * np.pi * 20 * t + i), np.cos(2 * np.pi * 35 * t)]) + 0.1 * rng.normal(size=(2, n))
        if i == 2:
            xy += 0.5 * np.sin(2 * np.pi * 67.7 * t)
        seg = Segment(f"s{i}", xy + 5.0, TS, st, role="train" if i == 0 else "test", source="synthetic",
                      units="px", novel_line_hz=67.7 if i == 2 else float("nan"))
        rows.append(seg.index_row(write_segment(root / "data", seg)))
        raws[seg.segment_id] = seg.xy
    index = write_index(root / "data", rows)
    warm = 100
    seg_rows = []
    for sid, raw in raws.items():
        arrays = {"raw": raw.astype(np.float32), "controllers": np.array(CONTROLLERS), "valid_from": warm, "ts": TS}
        fc = {}
        for j, c in enumerate(CONTROLLERS):
            res = (raw - raw.mean(axis=1, keepdims=True)) * (0.6 - 0.1 * j)
            arrays[f"residual_{c}"] = res.astype(np.float32)
            ref = raw + 0.05 * rng.normal(size=raw.shape)  # stands in for a forecast
            if c in ("persistence", "patchmlp", "oracle"):
                f = ref.copy()
                f[:, :warm] = np.nan
                fc[c] = f.astype(np.float32)
        write_npz(root / "simulate" / f"{sid}.npz", **arrays)
        write_npz(root / "forecasts" / f"{sid}.npz", warmup=warm, **fc)
        if sid == "s0":
            continue
        h = int(sid[1])
        for c in CONTROLLERS:
            for axis in "xy":
                g = 0.6 - 0.1 * CONTROLLERS.index(c) + (0.3 if (sid == "s2" and c == CONTROLLERS[2 % len(CONTROLLERS)]) else 0)
                seg_rows.append(dict(segment_id=sid, start_time=starts[h], hours=float(h), controller=c, axis=axis,
                                     rms=g, p2v=g, fwhm=g, rms_raw=1, p2v_raw=1, fwhm_raw=1,
                                     g_rms=g, g_p2v=g * 1.1, g_fwhm=g * 0.9))
    write_csv(root / "tables" / "segments.csv", pd.DataFrame(seg_rows))
    write_csv(root / "diagnostics" / "failures.csv", pd.DataFrame(dict(
        segment_id=["s1", "s2", "s3"], degraded_rms=[False, True, False], degraded_p2v=[False, True, False],
        degraded_fwhm=[False, True, False], degraded=[False, True, False],
        novel_peaks_hz=["", "67.7", ""], novel_excess_db=["", "20.0", ""])))
    red = [dict(predictor=p, axis=a, metric=m, reduction_pct=10.0 + k, std_pct=3.0, sem_pct=1.0, n_segments=3)
           for k, p in enumerate(["persistence", "linear", "patchmlp", "oracle", "feedforward"])
           for a in "xy" for m in ("rms", "p2v", "fwhm")]
    write_csv(root / "tables" / "reductions.csv", pd.DataFrame(red))
    write_json(root / "control" / "pid.json", {"kp": 0.5, "ki": 0.05, "kd": 0.0, "tuned": False})
    return root, index


CFG = {"figures": {"showcase_after_min": 135}, "control": {"mirror": {"f_hz": 200.0, "zeta": 0.35}, "delay_ms": 0.6},
       "diagnostics": {"nperseg": 1024, "fmax_hz": 300.0}, "record": {"segments": ["train", "showcase", "degraded"],
                                                                      "decimate": 4}}


def check_images(paths):
    """Every path exists and is non-empty; PNGs decode to an RGB(A) image."""
    assert paths
    for p in map(Path, paths):
        assert p.is_file() and p.stat().st_size > 0, p
        if p.suffix == ".png":
            img = mpimg.imread(p)
            assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50
        else:
            assert p.read_bytes()[:5] == b"%PDF-"

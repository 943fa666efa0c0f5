"""Stage ``record``: Rerun recordings of selected segments and of the whole test.

Writes ``<out-dir>/<segment_id>.rrd`` for each selected segment (config ``record.segments``:
``train``, ``showcase``, ``degraded`` or explicit segment ids), ``<out-dir>/overview.rrd``
(per-segment gains over the test) and ``<out-dir>/manifest.json`` (what was recorded and
why; written last, so it is the rule's completion marker). Recording ids carry the
dataset (the results folder's name) and a fresh run id, also in the manifest, so that
recordings of different datasets or runs never merge in the viewer.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import add_config_argument, load_config

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser("record", help="Rerun recordings (.rrd) of selected segments and an overview",
                       description=__doc__)
    add_config_argument(p)
    p.add_argument("--results-dir", required=True, help="results folder of the dataset (e.g. results/synthetic)")
    p.add_argument("--index", required=True, help="segment index (e.g. results/synthetic/data/index.csv)")
    p.add_argument("--out-dir", required=True, help="where the recordings go (e.g. results/synthetic/recordings)")
    p.set_defaults(func=run)


def run(args) -> int:
    for path in main(load_config(args.config), args.results_dir, args.index, args.out_dir):
        print(path)
    return 0


def select_segments(spec: list[str], index, failures, showcase_after_min: float) -> dict[str, str]:
    """``{segment_id: reason}`` for the config's ``record.segments`` entries, in order."""
    from ..errors import ConfigError
    from ..results import degraded_ids, showcase_id

    ids = set(index["segment_id"].astype(str))
    chosen: dict[str, str] = {}
    for item in spec:
        if item == "train":
            chosen.setdefault(str(index.loc[index["role"] == "train", "segment_id"].iloc[0]), "train")
        elif item == "showcase":
            chosen.setdefault(showcase_id(index, showcase_after_min), "showcase")
        elif item == "degraded":
            for s in degraded_ids(failures):
                chosen.setdefault(s, "degraded")
        elif str(item) in ids:
            chosen.setdefault(str(item), "selected")
        else:
            raise ConfigError(f"record.segments: {item!r} is neither train, showcase, degraded nor a segment id")
    return chosen


def main(cfg: dict, results_dir: str | Path, index: str | Path, out_dir: str | Path) -> list[Path]:
    """Write the recordings and the manifest; return the paths written (``cfg``: anything :func:`load_config` takes)."""
    import numpy as np
    import pandas as pd

    from .. import recording
    from ..data.segments import read_index
    from ..errors import DataError
    from ..results import load_simulation, read_events
    from ..io import write_json

    cfg = load_config(cfg)
    results, out = Path(results_dir), Path(out_dir)
    idx = read_index(index)
    synthetic = bool((idx["source"].astype(str) == "synthetic").any())
    spec = list(cfg["record"]["segments"])
    decimate = int(cfg["record"]["decimate"])
    fail_path = results / "diagnostics" / "failures.csv"
    failures = pd.read_csv(fail_path, dtype={"segment_id": str}) if fail_path.is_file() else None
    if failures is None and "degraded" in spec:
        raise DataError(f"{fail_path}: not found (needed for record.segments 'degraded'; run evaluate first)")
    chosen = select_segments(spec, idx, failures, float(cfg["figures"]["showcase_after_min"]))
    dataset, run_id = results.resolve().name, recording.new_run_id()
    paths = []
    manifest = {"synthetic": synthetic, "decimate": decimate, "dataset": dataset, "run_id": run_id, "segments": []}
    for sid, reason in chosen.items():
        sim = load_simulation(results / "simulate" / f"{sid}.npz")
        fc_path = results / "forecasts" / f"{sid}.npz"
        forecasts = {}
        if fc_path.is_file():
            with np.load(fc_path, allow_pickle=False) as z:
                forecasts = {k: z[k].astype(np.float64) for k in z.files
                             if k != "warmup" and z[k].ndim == 2 and z[k].shape == sim["raw"].shape}
        ts = sim["ts"] if np.isfinite(sim["ts"]) else float(idx.set_index("segment_id").loc[sid, "ts_s"])
        path = out / f"{sid}.rrd"
        recording.record_segment(path, sid, ts, sim["raw"], sim["residual"], sim["mirror"], forecasts,
                                 decimate=decimate, synthetic=synthetic, role=reason, dataset=dataset,
                                 run_id=run_id, extras=sim["extra"], events=read_events(results, sid))
        paths.append(path)
        manifest["segments"].append({"segment_id": sid, "reason": reason, "file": path.name,
                                     "recording_id": recording.recording_id(dataset, run_id, f"segment-{sid}")})
        log.info("recorded %s (%s) -> %s", sid, reason, path)
    seg_path = results / "tables" / "segments.csv"
    if not seg_path.is_file():
        raise DataError(f"{seg_path}: not found (run the evaluate stage first)")
    overview = out / "overview.rrd"
    recording.record_overview(overview, pd.read_csv(seg_path, dtype={"segment_id": str}), failures,
                              synthetic=synthetic, dataset=dataset, run_id=run_id)
    paths.append(overview)
    manifest["overview"] = overview.name
    manifest["overview_recording_id"] = recording.recording_id(dataset, run_id, "overview")
    write_json(out / "manifest.json", manifest)
    paths.append(out / "manifest.json")
    return paths

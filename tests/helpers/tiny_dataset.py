"""A tiny prepared dataset and model config shared by the train and forecast stage tests."""

import numpy as np

from predictive_pointing.data.segments import Segment, write_index, write_segment

TS = 2.44e-4
CFG = {
    "model": {"window": 200, "patch": 20, "d_model": 16, "hidden": [32, 16], "horizon": 5, "epochs": 2,
              "batch_size": 64, "chunk": 256, "trainer": "fast", "device": "cpu", "threads": 1},
    "linear": {"orders": [4, 8], "ridge": 1e-6},
    "predictors": ["persistence", "linear", "patchmlp"],
}


def make_dataset(folder, source="synthetic"):
    rng = np.random.default_rng(0)
    rows = []
    for i, (n, role) in enumerate([(1500, "train"), (700, "test")]):
        t = np.arange(n) * TS
        xy = np.vstack([np.sin(2 * np.pi * 21 * t) + 0.05 * rng.standard_normal(n),
                        5 + np.cos(2 * np.pi * 37 * t) + 0.05 * rng.standard_normal(n)])
        seg = Segment(f"seg{i:03d}", xy, TS, f"2024-01-01T00:0{i}:00", role=role, source=source,
                      provenance="test", units="px")
        rows.append(seg.index_row(write_segment(folder, seg)))
    return write_index(folder, rows)

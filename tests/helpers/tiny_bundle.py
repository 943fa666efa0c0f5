"""A tiny real results folder (tune + linear + Patch-MLP on two short segments) and its bundles, built once."""

from pathlib import Path

import numpy as np

from predictive_pointing.data.segments import Segment, write_index, write_segment

TS = 2.44e-4
CFG = {
    "data": {"name": "tiny"},
    "model": {"window": 200, "patch": 20, "d_model": 16, "hidden": [32, 16], "horizon": 5, "epochs": 2,
              "batch_size": 64, "chunk": 256, "trainer": "fast", "device": "cpu", "threads": 1},
    "linear": {"orders": [4, 8], "ridge": 1e-6},
    "predictors": ["persistence", "linear", "patchmlp"],
    "controllers": ["feedforward", "lqg", "feedforward_neural", "patchmlp_control"],
    "lqg": {"nperseg": 1024, "median_hz": 60.0},
}
CONTROLLERS = ["traditional", "persistence", "linear", "patchmlp", "feedforward", "lqg", "feedforward_neural",
               "patchmlp_control"]


def signal(n: int, seed: int) -> np.ndarray:
    """Two lines, a drift and noise around a beam far from the origin (as a camera sees it)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    return np.vstack([300 + np.sin(2 * np.pi * 21 * t) + 0.3 * np.sin(2 * np.pi * 97 * t) + 0.05 * rng.standard_normal(n),
                      200 + np.cos(2 * np.pi * 37 * t) + 2 * t + 0.05 * rng.standard_normal(n)])


def build(root: Path) -> tuple[dict, Path]:
    """``(cfg, results_dir)`` with ``export/<controller>/`` for every controller of :data:`CONTROLLERS`."""
    from predictive_pointing.config import load_config
    from predictive_pointing.deploy.export import export_bundles
    from predictive_pointing.stages import train, tune

    cfg = load_config(CFG)
    res = Path(root) / "tiny"
    if (res / "export" / "done").is_file():
        return cfg, res
    rows = []
    for i, (n, role) in enumerate([(3000, "train"), (2500, "test")]):
        seg = Segment(f"seg{i:03d}", signal(n, i), TS, f"2024-01-01T00:0{i}:00", role=role, source="synthetic",
                      provenance="test", units="px")
        rows.append(seg.index_row(write_segment(res / "data", seg)))
    index = write_index(res / "data", rows)
    tune.main(cfg, index, res / "control")
    train.main(cfg, index, res / "models", model="linear", threads=1, progress=False)
    train.main(cfg, index, res / "models", model="patchmlp", threads=1, progress=False)
    neural_feedforward(res)
    export_bundles(cfg, res, res / "export", check_windows=200)
    (res / "export" / "done").write_text("")
    return cfg, res


def neural_feedforward(res: Path) -> None:
    """``models/feedforward_neural.pt``: a small Patch-MLP with output offset L (random weights, seeded)
    and the tuned linear feedforward as its warm start (what control_train would save)."""
    import torch

    from predictive_pointing.control.feedforward import FeedforwardFIR
    from predictive_pointing.control.neural_feedforward import NeuralFeedforwardModel
    from predictive_pointing.model.patch_mlp import MinMaxScaler, PatchMLP

    ff = FeedforwardFIR.load(res / "control" / "feedforward.npz")
    torch.manual_seed(3)
    model = PatchMLP(window=200, patch=20, d_model=16, hidden=(32, 16), horizon=ff.L)
    with torch.no_grad():
        model.mlp[-1].weight.mul_(0.1)
    scaler = MinMaxScaler.fit(signal(3000, 0))
    NeuralFeedforwardModel(model, scaler, ff.L, ff.h, TS).save(res / "models" / "feedforward_neural.pt")
    # patchmlp_control: a forecaster checkpoint (here the trained one, perturbed)
    from predictive_pointing.model.checkpoint import load_checkpoint, save_checkpoint

    fmodel, fscaler, meta = load_checkpoint(res / "models" / "patchmlp.pt")
    with torch.no_grad():
        fmodel.mlp[-1].bias.add_(0.01)
    save_checkpoint(res / "models" / "patchmlp_control.pt", fmodel, fscaler, meta["ts"])


def recorded_xy(res: Path) -> np.ndarray:
    from predictive_pointing.data.segments import read_index, read_segment

    idx = read_index(res / "data" / "index.csv")
    row = idx[idx["role"] == "test"].iloc[0]
    return read_segment(row["path"], row).xy

"""Stage train-control: every variant writes its files, which the registry's controllers load."""

import json

import numpy as np
import pandas as pd
import pytest
import torch

from helpers.tiny_dataset import CFG
from predictive_pointing.cli import main as cli_main
from predictive_pointing.config import load_config
from predictive_pointing.control.neural_feedforward import NeuralFeedforwardModel
from predictive_pointing.data.segments import Segment, write_index, write_segment
from predictive_pointing.stages import train as train_stage
from predictive_pointing.stages import train_control, tune

torch.set_num_threads(1)
TS = 2.0e-4  # not the default twin's


def make_dataset(folder):
    """A 3000-sample training segment (the mirror's history needs room on both sides of the split) and a test one."""
    rng = np.random.default_rng(0)
    rows = []
    for i, (n, role) in enumerate([(3000, "train"), (900, "test")]):
        t = np.arange(n) * TS
        xy = np.vstack([40 * np.sin(2 * np.pi * 29 * t) + rng.standard_normal(n),
                        -300 + 20 * np.cos(2 * np.pi * 61 * t) + rng.standard_normal(n)])
        seg = Segment(f"seg{i:03d}", xy, TS, f"2024-01-01T00:0{i}:00", role=role, source="local", provenance="test",
                      units="nm")
        rows.append(seg.index_row(write_segment(folder, seg)))
    return write_index(folder, rows)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("cl")
    index = make_dataset(root / "data")
    cfg = load_config({**CFG, "control": {"pid": {"tune": False}, "feedforward": {"taps": 8}},
                       "control_learning": {"epochs": 1, "chunk": 256, "warm_taps": 16, "forecaster": {"lr": 1e-4},
                                            "robust": {"n_draws": 3}}})
    tune.main(cfg, index, root / "control")
    train_stage.main(cfg, index, root / "models", model="patchmlp", threads=1, progress=False)
    return root, index, cfg


def test_every_variant_and_the_sensitivity_table(tiny):
    root, index, cfg = tiny
    models = root / "models"
    for variant in ("feedforward_neural", "feedforward_neural_robust", "feedforward_robust", "patchmlp_control"):
        written = train_control.main(cfg, index, root / "control", models, variant, threads=1)
        assert all(p.is_file() for p in written), variant
    hist = json.loads((models / "feedforward_neural_history.json").read_text())
    assert hist["lag"] == 5 and hist["best_val_loss"] <= hist["init_val_loss"]
    assert len(json.loads((models / "feedforward_neural_robust_history.json").read_text())["drawn_mirrors"]) == 3
    hist_c = json.loads((models / "patchmlp_control_history.json").read_text())
    assert hist_c["lag"] == 5 and hist_c["kind"] == "forecaster"
    net = NeuralFeedforwardModel.load(models / "feedforward_neural.pt")
    assert net.L == 5 and net.model.cfg.window == 200

    cfg = load_config({**cfg, "controllers": ["feedforward", "feedforward_adaptive", "feedforward_identified"],
                       "identification": {"identify_s": 0.2}, "control": {**cfg["control"], "mirror_readback": True}})
    out = train_control.main(cfg, index, root / "control", models, "sensitivity")
    table = pd.read_csv(out[0])
    assert set(table.variant) == {"feedforward", "feedforward_robust", "feedforward_neural", "feedforward_neural_robust",
                                  "feedforward_adaptive", "feedforward_identified"}
    assert set(table.f_error_pct) == {-20.0, -10.0, -5.0, 0.0, 5.0, 10.0, 20.0}
    matched = table[(table.f_error_pct == 0) & (table.zeta_error_pct == 0)]
    np.testing.assert_allclose(matched.rms_ratio_x, 1.0)
    summary = json.loads(out[1].read_text())
    checks = summary["half_loss_check"]
    assert set(checks) == {"feedforward_robust@f-10%", "feedforward_robust@f+10%",
                           "feedforward_neural_robust@f-10%", "feedforward_neural_robust@f+10%",
                           "feedforward_identified@f-10%", "feedforward_identified@f+10%"}
    # the identified mirror loses less than the adaptive feedforward, which measures none (the
    # half-loss criterion on a long signal: tests/control/test_mirror_id.py)
    for sign in "-+":
        c = checks[f"feedforward_identified@f{sign}10%"]
        assert c["robust_loss_pct"] < c["nominal_loss_pct"], c


def test_cli_refuses_a_missing_forecaster(tiny, tmp_path, capsys):
    root, index, cfg = tiny
    import yaml

    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg))
    rc = cli_main(["train-control", "--config", str(cfg_path), "--index", str(index), "--control-dir",
                   str(root / "control"), "--models-dir", str(tmp_path / "empty"), "--model", "patchmlp_control"])
    assert rc == 2
    assert "patchmlp.pt" in capsys.readouterr().err

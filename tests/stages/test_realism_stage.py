"""Stage realism on a tiny dataset: the table, the known answer (downstream, exact model, no noise), the figure."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing.realism import COLUMNS
from predictive_pointing.stages import realism, tune
from tiny_dataset import make_dataset


def config(**realism_cfg):
    r = {"sensing": ["downstream"], "noise_levels": [0.0, "floor"], "mirror_error_pct": [0, 10],
         "segments": 1, "duration_s": None}
    r.update(realism_cfg)
    return {"model": {"horizon": 5}, "predictors": ["persistence"], "controllers": ["feedforward"],
            "control": {"pid": {"starts": 2, "maxiter": 60}, "feedforward": {"taps": 8, "ridge": 1e-4},
                        "servo_gains": "upstream"},  # the predictive PIDs keep the reference's gains
            "realism": r}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("realism")
    index = make_dataset(root / "data")
    tune.main(config(), index, root / "control")
    out = realism.main(config(), index, root / "control", root / "models", root / "tables" / "realism.csv",
                       root / "figures" / "realism.png")
    return out, pd.read_csv(out["table"])


def test_table_and_figure(built):
    out, t = built
    assert list(t.columns) == COLUMNS
    assert len(t) == (1 + 2 * 2) * 4 * 2  # conditions x (traditional, persistence, oracle, feedforward) x axes
    assert out["png"].stat().st_size > 0 and out["pdf"].stat().st_size > 0
    ok = t[t["status"] == "ok"]
    assert ok["reduction_pct"].notna().all() and ok["rms"].notna().all()
    assert np.allclose(ok[ok["controller"] == "traditional"]["reduction_pct"], 0.0)
    assert (t[t["noise"].astype(str) == "floor"]["noise_std_x"] > 0).all()
    flagged = t[t["status"] != "ok"]
    assert flagged["status"].str.match("^(diverged|unstable): ").all() and flagged["reduction_pct"].isna().all()


def test_downstream_exact_model_no_noise_equals_the_reference(built):
    _, t = built
    key = ["controller", "axis"]
    ref = t[t["reference"]].set_index(key)["rms"]
    dn = t[(t["sensing"] == "downstream") & (t["noise"].astype(str) == "0") & (t["mirror_error_pct"] == 0)]
    dn = dn.set_index(key)["rms"]
    for c in ("persistence", "oracle", "feedforward"):
        for axis in ("x", "y"):
            assert dn[(c, axis)] == pytest.approx(ref[(c, axis)], rel=1e-9)
    # the PID on the measured residual has its own loop (the delay inside it)
    assert dn[("traditional", "x")] != pytest.approx(ref[("traditional", "x")], rel=1e-6)


def test_readback_dimension_when_configured(tmp_path):
    """realism.readback [false, 0, 0.2]: an exact readback with an exact model is the model path's answer;
    its noise costs the controllers on d_hat, not the PID on the residual."""
    index = make_dataset(tmp_path / "data")
    cfg = config(noise_levels=[0.0], mirror_error_pct=[0], readback=[False, 0.0, 0.2])
    tune.main(cfg, index, tmp_path / "control")
    out = realism.main(cfg, index, tmp_path / "control", tmp_path / "models", tmp_path / "realism.csv",
                       tmp_path / "realism.png")
    t = pd.read_csv(out["table"], dtype={"readback": str})
    assert len(t) == (1 + 3) * 4 * 2
    dn = t[~t["reference"]].set_index(["readback", "controller", "axis"])["rms"]
    for c in ("traditional", "persistence", "oracle", "feedforward"):
        for axis in ("x", "y"):
            assert dn[("0", c, axis)] == pytest.approx(dn[("no", c, axis)], rel=1e-9)
            if c == "traditional":
                assert dn[("0.2", c, axis)] == pytest.approx(dn[("no", c, axis)], rel=1e-9)
            else:
                assert dn[("0.2", c, axis)] > dn[("0", c, axis)]

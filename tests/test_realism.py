"""Realism table: the grid, segment choice, reductions vs the PID in the same conditions, flagged rows."""

import numpy as np
import pandas as pd
import pytest

from predictive_pointing import realism


def test_conditions_start_with_the_reference():
    conds = realism.conditions({"sensing": ["downstream", "upstream"], "noise_levels": [0.0, "floor"],
                                "mirror_error_pct": [0, -10, 10]})
    assert len(conds) == 1 + 2 * 2 * 3
    assert conds[0] == realism.Condition("upstream", 0.0, 0.0, reference=True)
    assert sum(c.reference for c in conds) == 1
    assert {c.noise_label for c in conds} == {"0", "floor"}


def test_select_segments_evenly_spaced_in_time():
    times = pd.date_range("2024-01-01", periods=11, freq="5min").strftime("%Y-%m-%dT%H:%M:%S")
    index = pd.DataFrame({"segment_id": [f"s{i}" for i in range(11)], "role": ["train"] + ["test"] * 10,
                          "start_time": list(times)})
    index = index.iloc[::-1]  # not in time order
    picked = [r["segment_id"] for r in realism.select_segments(index, 3)]
    assert picked == ["s1", "s5", "s10"]  # positions 0, round(4.5) = 4, 9 of the time-ordered tests
    assert len(realism.select_segments(index, 50)) == 10


def _rows():
    rows = []
    for seg, scale in (("a", 1.0), ("b", 2.0)):
        for ref, sensing, trad, pred in ((True, "upstream", 1.0, 0.8), (False, "downstream", 1.2, 1.08)):
            for c, rms in (("traditional", trad), ("linear", pred), ("feedforward", 0.5)):
                for axis in ("x", "y"):
                    status = "ok"
                    if c == "feedforward" and not ref:
                        status, rms = "diverged: controller 'feedforward': unstable", float("nan")
                    rows.append({"segment_id": seg, "sensing": sensing, "noise": "floor" if not ref else "0",
                                 "noise_std_x": 0.0, "noise_std_y": 0.0, "mirror_error_pct": 0.0 if ref else 10.0,
                                 "reference": ref, "controller": c, "axis": axis, "rms": rms * scale,
                                 "iterations": 3, "status": status})
    return rows


def test_summary_reductions_retained_and_flags():
    t = realism.summarise(_rows())
    assert list(t.columns) == realism.COLUMNS
    row = t[(t["controller"] == "linear") & (t["axis"] == "x") & ~t["reference"]].iloc[0]
    assert row["reduction_pct"] == pytest.approx(10.0)  # (1.2 - 1.08) / 1.2, both segments
    assert row["std_pct"] == pytest.approx(0.0) and row["n_segments"] == 2
    assert row["retained_pct"] == pytest.approx(50.0)  # 10 % of the reference's 20 %
    ref = t[(t["controller"] == "linear") & t["reference"]].iloc[0]
    assert ref["reduction_pct"] == pytest.approx(20.0) and ref["retained_pct"] == pytest.approx(100.0)
    trad = t[t["controller"] == "traditional"]
    assert np.allclose(trad["reduction_pct"], 0.0)
    bad = t[(t["controller"] == "feedforward") & ~t["reference"]]
    assert (bad["status"].str.startswith("diverged")).all() and bad["n_segments"].eq(0).all()
    assert bad["reduction_pct"].isna().all()  # no number made up for a diverging loop


def test_readback_dimension():
    """null: one value, the control section's readback; a list: false (none), true (control.readback), levels."""
    base = {"sensing": ["downstream", "upstream"], "noise_levels": [0.0], "mirror_error_pct": [0, 10]}
    ctl = {"mirror_readback": False, "readback": {"noise": 0.05}}
    conds = realism.conditions({**base, "readback": None}, ctl)
    assert len(conds) == 1 + 2 * 2 and {c.readback_label for c in conds} == {"no"}
    assert realism.conditions({**base, "readback": None}) == conds  # no control section: no readback
    assert {c.readback for c in realism.conditions(base, {**ctl, "mirror_readback": True})[1:]} == {0.05, False}
    conds = realism.conditions({**base, "readback": [False, True, 0.0, 0.2]}, ctl)
    down = [c for c in conds[1:] if c.sensing == "downstream"]
    assert len(conds) == 1 + 4 * 2 + 2  # upstream has no readback dimension
    assert [c.readback_label for c in down[::2]] == ["no", "0.05", "0", "0.2"]
    with pytest.raises(realism.ConfigError, match="realism.readback"):
        realism.conditions({**base, "readback": ["yes"]}, ctl)


def test_summary_keeps_readback_conditions_apart():
    rows = _rows()
    extra = [{**r, "readback": "0.1", "rms": r["rms"] * (1.1 if r["controller"] != "traditional" else 1.0)}
             for r in rows if not r["reference"]]
    t = realism.summarise([{**r, "readback": "no"} for r in rows] + extra)
    lin = t[(t["controller"] == "linear") & (t["axis"] == "x") & ~t["reference"]].set_index("readback")
    assert lin.loc["no", "reduction_pct"] == pytest.approx(10.0)
    assert lin.loc["0.1", "reduction_pct"] == pytest.approx((1.2 - 1.08 * 1.1) / 1.2 * 100)
    assert set(realism.summarise(rows)["readback"]) == {"no"}  # rows without the key: no readback

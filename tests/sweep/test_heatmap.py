"""Heat maps of the sweep: grid layout, break-even detection, files written."""

import numpy as np
import pandas as pd

from predictive_pointing.sweep.heatmap import grid, has_break_even, plot_controller
from predictive_pointing.sweep.points import DELAY_KEY, FREQ_KEY


def _summary(missing=None):
    rows = []
    for d in (0.3, 0.6, 0.9):
        for f in (100, 200, 400):
            if (d, f) == missing:
                continue
            for axis in "xy":
                # pays off at long delay and slow mirror; loses at short delay
                red = 40 * (d - 0.45) - 0.02 * (f - 100) + (0 if axis == "x" else 5)
                rows.append({"point": f"{d}_{f}", DELAY_KEY: d, FREQ_KEY: f, "controller": "linear", "axis": axis,
                             "metric": "rms", "reduction_pct": red})
    return pd.DataFrame(rows)


def test_grid_places_values_and_leaves_holes():
    s = _summary(missing=(0.6, 200))
    xs, ys, z = grid(s[s["axis"] == "x"])
    assert list(xs) == [0.3, 0.6, 0.9] and list(ys) == [100, 200, 400]
    assert np.isnan(z[1, 1]) and np.isfinite(z).sum() == 8
    assert z[0, 2] == 40 * (0.9 - 0.45)  # (f=100, d=0.9)
    assert z[2, 0] == 40 * (0.3 - 0.45) - 0.02 * 300


def test_break_even_needs_both_signs():
    assert has_break_even(np.array([[-1.0, 2.0]]))
    assert not has_break_even(np.array([[1.0, 2.0], [np.nan, 3.0]]))
    assert not has_break_even(np.full((2, 2), np.nan))


def test_plot_writes_png_and_pdf(tmp_path):
    paths = plot_controller(_summary(), "linear", "rms", {}, tmp_path / "heatmap_linear")
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_plot_uses_base_values_for_unswept_axes(tmp_path):
    s = _summary().drop(columns=[FREQ_KEY]).drop_duplicates(["point", "axis"])
    paths = plot_controller(s, "linear", "rms", {DELAY_KEY: 0.6, FREQ_KEY: 200.0}, tmp_path / "h")
    assert paths[0].is_file()


def test_facets_leave_out_a_key_fixed_by_the_others():
    from predictive_pointing.sweep.heatmap import facet_keys

    rows = [{DELAY_KEY: d, FREQ_KEY: f, "control.mirror.zeta": z, "model.horizon": 5 if d < 1 else 8, "axis": "x"}
            for d in (0.6, 1.5) for f in (100, 200) for z in (0.2, 0.7)]
    frame = pd.DataFrame(rows)
    assert facet_keys(frame, ["control.mirror.zeta", "model.horizon"]) == ["control.mirror.zeta"]
    both = pd.concat([frame, frame.assign(**{"model.horizon": 12})])
    assert facet_keys(both, ["control.mirror.zeta", "model.horizon"]) == ["control.mirror.zeta", "model.horizon"]

"""sweep/summary.csv from point folders (point.json + tables/reductions.csv)."""

import pandas as pd
import pytest

from predictive_pointing.errors import DataError
from predictive_pointing.io import write_csv, write_json
from predictive_pointing.sweep.aggregate import VALUE_COLUMNS, summary_table


def _point(root, name, params, red_x):
    folder = root / name
    write_json(folder / "point.json", {"point": name, "params": params})
    rows = [dict(predictor=c, axis=a, metric=m, reduction_pct=red_x if a == "x" else -red_x, std_pct=1.0,
                 sem_pct=0.5, median_pct=0.0, reduction_of_mean_pct=0.0, gain_baseline_mean=0.4,
                 gain_predictor_mean=0.4 * (1 - red_x / 100) if a == "x" else 0.3, n_segments=3)
            for c in ("linear", "feedforward") for a in "xy" for m in ("rms", "p2v", "fwhm")]
    write_csv(folder / "tables" / "reductions.csv", pd.DataFrame(rows))
    return folder


def test_summary_rows_and_values(tmp_path):
    a = _point(tmp_path, "control.delay_ms~0.3", {"control.delay_ms": 0.3}, 10.0)
    b = _point(tmp_path, "control.delay_ms~0.9", {"control.delay_ms": 0.9}, 25.0)
    table = summary_table([a, b])
    assert list(table.columns) == ["point", "control.delay_ms", *VALUE_COLUMNS]
    assert len(table) == 2 * 2 * 2 * 3
    row = table[(table["point"] == "control.delay_ms~0.9") & (table["controller"] == "linear")
                & (table["axis"] == "x") & (table["metric"] == "rms")].iloc[0]
    assert row["control.delay_ms"] == 0.9 and row["reduction_pct"] == 25.0
    assert row["gain"] == pytest.approx(0.3) and row["gain_traditional"] == pytest.approx(0.4)


def test_missing_or_inconsistent_points(tmp_path):
    a = _point(tmp_path, "p~1", {"control.delay_ms": 0.3}, 10.0)
    b = _point(tmp_path, "p~2", {"control.mirror.f_hz": 100}, 10.0)
    with pytest.raises(DataError, match="point sets"):
        summary_table([a, b])
    with pytest.raises(DataError, match="point.json"):
        summary_table([tmp_path / "absent"])
    (a / "tables" / "reductions.csv").unlink()
    with pytest.raises(DataError, match="reductions"):
        summary_table([a])

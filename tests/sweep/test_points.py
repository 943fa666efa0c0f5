"""The sweep table: checked columns, Paramspace names, each point's config."""

import pandas as pd
import pytest
from snakemake.utils import Paramspace

from predictive_pointing.config import load_config
from predictive_pointing.errors import ConfigError
from predictive_pointing.sweep import points


def _table(tmp_path, text):
    path = tmp_path / "sweep.tsv"
    path.write_text(text)
    return path


def test_names_and_values_in_table_order(tmp_path):
    path = _table(tmp_path, "# a comment\ncontrol.delay_ms\tcontrol.mirror.f_hz\tmodel.horizon\n0.3\t150\t5\n0.9\t400\t8\n")
    pts = points.read_points(path)
    assert list(pts) == [
        "control.delay_ms~0.3_control.mirror.f_hz~150_model.horizon~5",
        "control.delay_ms~0.9_control.mirror.f_hz~400_model.horizon~8",
    ]
    second = pts["control.delay_ms~0.9_control.mirror.f_hz~400_model.horizon~8"]
    assert second == {"control.delay_ms": 0.9, "control.mirror.f_hz": 400, "model.horizon": 8}
    assert type(second["model.horizon"]) is int and type(second["control.delay_ms"]) is float


def test_names_follow_paramspace_layout():
    # plain column names: Paramspace's own instance_patterns work, and ours must agree with them
    df = pd.DataFrame({"alpha": [1, 2], "beta": [0.5, 0.25]})
    space = points.paramspace(df)
    ours = [points.point_name(space, row) for row in df.itertuples(index=False, name=None)]
    assert ours == list(Paramspace(df, filename_params="*").instance_patterns) == ["alpha~1_beta~0.5", "alpha~2_beta~0.25"]


@pytest.mark.parametrize("header,row,fragment", [
    ("model.window", "100", "model.window"),
    ("data.source", "synthetic", "data.source"),
    ("control.no_such_key", "1", "not a config key"),
    ("control.mirror", "1", "expected a scalar"),
])
def test_refuses_columns(tmp_path, header, row, fragment):
    with pytest.raises(ConfigError, match=fragment):
        points.read_table(_table(tmp_path, f"{header}\n{row}\n"))


def test_refuses_empty_cells_duplicates_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="empty cell"):
        points.read_table(_table(tmp_path, "control.delay_ms\tcontrol.mirror.f_hz\n0.3\t\n"))
    with pytest.raises(ConfigError, match="row 2 repeats"):
        points.read_table(_table(tmp_path, "control.delay_ms\n0.3\n0.3\n"))
    with pytest.raises(ConfigError, match="not found"):
        points.read_table(tmp_path / "absent.tsv")


def test_apply_sets_nested_keys_and_validates():
    base = load_config({})
    cfg = points.apply(base, {"control.mirror.f_hz": 350, "control.delay_ms": 0.2, "model.horizon": 7})
    assert cfg["control"]["mirror"] == {"f_hz": 350, "zeta": base["control"]["mirror"]["zeta"]}
    assert cfg["control"]["delay_ms"] == 0.2 and cfg["model"]["horizon"] == 7
    assert base["control"]["mirror"]["f_hz"] != 350  # the run's config is untouched
    with pytest.raises(ConfigError, match="control.delay_ms"):
        points.apply(base, {"control.delay_ms": -1.0})


def test_model_key_only_for_another_horizon():
    base = load_config({})
    h = base["model"]["horizon"]
    assert points.model_key(points.apply(base, {"control.delay_ms": 0.1}), base) is None
    assert points.model_key(points.apply(base, {"model.horizon": h + 3}), base) == f"horizon~{h + 3}"


def test_default_tables_are_valid():
    from predictive_pointing.config import REPO_ROOT

    small = points.read_points(REPO_ROOT / "config" / "sweep.tsv")
    assert len(small) >= 9
    assert {k for p in small.values() for k in p} >= {points.DELAY_KEY, points.FREQ_KEY}
    large = points.read_table(REPO_ROOT / "config" / "sweep_large.tsv")
    assert len(large) > len(small)

"""The sweep table: one row per point, one column per dotted config key.

``config/sweep.tsv`` (tab-separated, ``#`` starts a comment line)::

    control.delay_ms	control.mirror.f_hz
    0.3	150
    0.6	200

Columns may name any scalar key of the ``control`` section (``control.delay_ms``,
``control.model_latency_ms``, ``control.mirror.f_hz``, ``control.mirror.zeta``, ...) and
``model.horizon``: the keys that change the loop but not what a model learns from the
data, plus the horizon, which gets its own model (see :func:`model_key`). Anything else
(the data, the window, the architecture) is a different study and is refused.

Point names come from Snakemake's :class:`snakemake.utils.Paramspace` with every column
in the name (``control.delay_ms~0.3_control.mirror.f_hz~150``), so a point's folder says
what it is and a changed row is a new folder (only that point reruns).
"""

from __future__ import annotations

import copy
import functools
from pathlib import Path

from ..errors import ConfigError

#: the sections whose scalar keys may be swept, and the single model key that may be
SWEEPABLE_SECTIONS = ("control",)
SWEEPABLE_MODEL_KEYS = ("model.horizon",)
#: the heat-map axes
DELAY_KEY = "control.delay_ms"
FREQ_KEY = "control.mirror.f_hz"


def _schema_leaf(schema: dict, key: str) -> dict | None:
    """The schema node of a dotted key, or None when the schema has no such key."""
    node = schema
    for part in key.split("."):
        props = node.get("properties", {})
        if part not in props:
            return None
        node = props[part]
    return node


def check_columns(columns, schema: dict, origin: str) -> None:
    """Refuse columns that are not sweepable scalar config keys (one-line message naming it)."""
    for col in columns:
        section = col.split(".")[0]
        if col not in SWEEPABLE_MODEL_KEYS and section not in SWEEPABLE_SECTIONS:
            raise ConfigError(
                f"{origin}: column {col!r}: expected a control.* key or model.horizon "
                "(other keys change what the model learns: make a separate run)"
            )
        leaf = _schema_leaf(schema, col)
        if leaf is None:
            raise ConfigError(f"{origin}: column {col!r} is not a config key (see workflow/schemas/config.schema.yaml)")
        if leaf.get("type") in ("object", "array"):
            raise ConfigError(f"{origin}: column {col!r} is a {leaf['type']}, expected a scalar config key")


def read_table(path: str | Path):
    """The sweep table as a DataFrame (file order), checked: known keys, no empty cell, no duplicate row."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: sweep table not found (sweep.table)")
    try:
        df = pd.read_csv(path, sep="\t", comment="#", skip_blank_lines=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not a tab-separated table ({exc})") from None
    df.columns = [str(c).strip() for c in df.columns]
    if df.empty or not len(df.columns):
        raise ConfigError(f"{path}: expected a header of config keys and at least one row")
    if len(set(df.columns)) != len(df.columns):
        raise ConfigError(f"{path}: a column appears twice")
    check_columns(df.columns, _schema(), str(path))
    if df.isna().any().any():
        col = df.columns[df.isna().any()][0]
        raise ConfigError(f"{path}: column {col!r} has an empty cell (every point sets every column)")
    if df.duplicated().any():
        row = int(df.index[df.duplicated()][0]) + 1
        raise ConfigError(f"{path}: row {row} repeats an earlier point")
    return df.reset_index(drop=True)


def paramspace(df):
    """Snakemake's :class:`~snakemake.utils.Paramspace` of the table: one wildcard ``point``, every column in the name."""
    from snakemake.utils import Paramspace

    return Paramspace(df, filename_params="*", single_wildcard="point")


def _plain(value):
    """numpy scalars as plain Python numbers (for JSON and the config validator)."""
    return value.item() if hasattr(value, "item") else value


def point_name(space, values) -> str:
    """The Paramspace name of one row (``values`` in the table's column order).

    Formatted from the Paramspace's own layout (``space.pattern``, ``param_sep``,
    ``ordered_columns``): its ``instance_patterns`` reads rows with ``itertuples``, which
    renames dotted column names (``_0``, ``_1``), so the names are built here instead.
    """
    import pandas as pd

    row = dict(zip(space.dataframe.columns, values))
    parts = [f"{col}{space.param_sep}{'NA' if pd.isna(row[col]) else row[col]}" for col in space.ordered_columns]
    return space.pattern.format(*parts)


def points(df) -> dict[str, dict]:
    """``{point name: {dotted key: value}}`` in table order (names from :func:`paramspace`)."""
    space = paramspace(df)
    out = {}
    for values in df.itertuples(index=False, name=None):
        name = point_name(space, values)
        if "/" in name:
            raise ConfigError(f"sweep point {name!r}: a value contains '/', which cannot name a folder")
        out[name] = {k: _plain(v) for k, v in zip(df.columns, values)}
    if len(out) != len(df):
        raise ConfigError("sweep table: two rows give the same point name")
    return out


def read_points(path: str | Path) -> dict[str, dict]:
    """:func:`points` of :func:`read_table` of ``path``."""
    return points(read_table(path))


@functools.cache
def _schema() -> dict:
    from ..config import load_schema

    return load_schema()


@functools.cache
def _leaf_validator(key: str):
    import jsonschema

    leaf = _schema_leaf(_schema(), key)
    if leaf is None:
        raise ConfigError(f"sweep: {key!r} is not a config key (see workflow/schemas/config.schema.yaml)")
    return jsonschema.validators.validator_for(leaf)(leaf)


def apply(cfg: dict, overrides: dict) -> dict:
    """A deep copy of the (validated) ``cfg`` with the point's dotted keys set, each checked against its schema.

    The keys are scalar leaves with no constraint across keys, so checking each value
    against its own schema node is the full validation (and ~1000x cheaper than
    validating the whole config once per point of a large grid).
    """
    out = copy.deepcopy(cfg)
    for key, value in overrides.items():
        errors = list(_leaf_validator(key).iter_errors(value))
        if errors:
            raise ConfigError(f"sweep point: key {key}: {errors[0].message}")
        node = out
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def model_key(cfg: dict, base: dict) -> str | None:
    """Folder name of the point's own models, or None when it shares the run's models (same horizon)."""
    h = int(cfg["model"]["horizon"])
    return None if h == int(base["model"]["horizon"]) else f"horizon~{h}"

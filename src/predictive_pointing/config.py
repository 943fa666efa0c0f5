"""Loading and validating the workflow configuration outside Snakemake.

The schema is ``workflow/schemas/config.schema.yaml`` (the one the Snakefile validates
with); defaults are filled from it, so a partial config (e.g. one section passed by a
rule as JSON) is completed exactly as Snakemake would complete it.

Both the schema and the default config are read from the package's ``resources/``
folder, never through the source tree, so a non-editable install (``pip install .``)
works too: in the repository ``resources/*.yaml`` are symbolic links to
``workflow/schemas/config.schema.yaml`` and ``config/{config,quick}.yaml`` (one file each,
nothing to keep in step), and a wheel holds copies of them.
"""

from __future__ import annotations

import copy
import functools
import json
import os
from pathlib import Path

import yaml

from .errors import ConfigError

#: the source checkout's root; only meaningful for an editable install
REPO_ROOT = Path(__file__).resolve().parents[2]
#: package data (see the module docstring)
RESOURCES = Path(__file__).resolve().parent / "resources"
SCHEMA_PATH = RESOURCES / "config.schema.yaml"
DEFAULT_CONFIG = RESOURCES / "config.yaml"


def load_schema() -> dict:
    """The config schema (package data); parsed once per process (a copy each call)."""
    return copy.deepcopy(_schema())


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when present: ~10x faster
    try:
        return yaml.load(SCHEMA_PATH.read_text(), Loader=loader)
    except OSError as exc:
        raise ConfigError(f"{SCHEMA_PATH}: config schema not readable ({exc.strerror}); reinstall the package") from None


def schema_default(key: str):
    """The schema's default of the dotted config key ``key`` (e.g. ``"model.window"``).

    The one home of every default: dataclasses that mirror a config section take their
    field defaults from here. A mapping comes filled the way :func:`validate_config`
    fills it (``schema_default("data.columns")`` is ``{"time": None, "x": None, "y":
    None}``). Returns a fresh copy each call (lists and dicts may be changed freely);
    raises :class:`ConfigError` naming ``key`` where the schema has no such key or no
    default for it.
    """
    return copy.deepcopy(_schema_default(key))


@functools.lru_cache(maxsize=None)
def _schema_default(key: str):
    node = _schema()
    for depth, part in enumerate(key.split(".")):
        props = node.get("properties") if isinstance(node, dict) else None
        if not props or part not in props:
            where = ".".join(key.split(".")[:depth]) or "the top level"
            raise ConfigError(f"{key}: not a key of the config schema (no {part!r} under {where})")
        node = props[part]
    if "default" not in node:
        raise ConfigError(f"{key}: the config schema gives no default for this key")
    return _fill_defaults(copy.deepcopy(node["default"]), node)


def _fill_defaults(value, node: dict):
    """``value`` with the defaults of ``node``'s properties filled in, recursively (as validation does)."""
    if isinstance(value, dict):
        for prop, sub in node.get("properties", {}).items():
            if prop in value:
                value[prop] = _fill_defaults(value[prop], sub)
            elif "default" in sub:
                value[prop] = _fill_defaults(copy.deepcopy(sub["default"]), sub)
    return value


def load_config(source: str | os.PathLike | dict | None = None, validate: bool = True) -> dict:
    """Config from a YAML/JSON file path, a JSON string, a dict, or the default config.

    Missing keys are filled from the schema's defaults; an unknown key or a wrong value
    raises :class:`ConfigError` naming the key.
    """
    if source is None:
        source = DEFAULT_CONFIG
    if isinstance(source, dict):
        cfg = copy.deepcopy(source)
        origin = "config"
    elif isinstance(source, str) and source.lstrip().startswith("{"):
        try:
            cfg = json.loads(source)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"--config: not valid JSON ({exc})") from None
        origin = "--config JSON"
    else:
        path = Path(source)
        if not path.is_file():
            raise ConfigError(f"{path}: config file not found")
        try:
            cfg = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as exc:
            raise ConfigError(f"{path}: not valid YAML ({exc})") from None
        origin = str(path)
    if not isinstance(cfg, dict):
        raise ConfigError(f"{origin}: expected a mapping of sections at the top level")
    if validate:
        validate_config(cfg, origin)
    return cfg


def validate_config(cfg: dict, origin: str = "config") -> dict:
    """Validate ``cfg`` in place against the schema, filling defaults."""
    import jsonschema

    schema = load_schema()
    validator_cls = jsonschema.validators.validator_for(schema)
    validator = _with_defaults(validator_cls)(schema)
    errors = sorted(validator.iter_errors(cfg), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        key = ".".join(str(p) for p in err.absolute_path) or "(top level)"
        raise ConfigError(f"{origin}: key {key}: {err.message}")
    return cfg


def _with_defaults(validator_cls):
    """A validator that fills ``default`` values of properties (as snakemake's validate does)."""
    validate_props = validator_cls.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):
        if isinstance(instance, dict):
            for prop, sub in properties.items():
                if "default" in sub and prop not in instance:
                    instance[prop] = copy.deepcopy(sub["default"])
        yield from validate_props(validator, properties, instance, schema)

    return __import__("jsonschema").validators.extend(validator_cls, {"properties": set_defaults})


def add_config_argument(parser) -> None:
    """The ``--config`` option every stage takes."""
    parser.add_argument(
        "--config",
        default=str(DEFAULT_CONFIG),
        help="YAML/JSON config file, or an inline JSON object (default: the packaged copy of config/config.yaml)",
    )


def results_name(cfg: dict) -> str:
    """Name of the results folder: ``data.name`` or the source (``cfg`` as :func:`load_config` returns it)."""
    data = cfg["data"]
    return data["name"] or data["source"]

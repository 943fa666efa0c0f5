"""Check that a dataclass takes its field defaults, or a function its keyword defaults, from the
config schema (one home per default)."""

import dataclasses
import inspect

from predictive_pointing.config import schema_default


def _plain(value):
    """Tuples as lists (the schema's YAML has lists only)."""
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def field_defaults(cls) -> dict:
    """``{field: default}`` of every field of ``cls`` that has a default (or a default factory)."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def assert_schema_defaults(cls, keys: dict, not_config=()):
    """Every defaulted field of ``cls`` is either in ``keys`` (field -> dotted schema key) and
    defaults to that key's schema default, or named in ``not_config`` (no config key)."""
    defaults = field_defaults(cls)
    assert set(defaults) == set(keys) | set(not_config), (
        f"{cls.__name__}: fields with defaults {sorted(defaults)} vs mapped {sorted(set(keys) | set(not_config))}")
    differ = {f: (defaults[f], schema_default(k)) for f, k in keys.items() if _plain(defaults[f]) != schema_default(k)}
    assert not differ, f"{cls.__name__}: defaults differ from the schema's (field: (dataclass, schema)): {differ}"


def keyword_defaults(func) -> dict:
    """``{parameter: default}`` of every parameter of ``func`` (a function, or a class: its ``__init__``) with a default."""
    return {name: p.default for name, p in inspect.signature(func).parameters.items()
            if p.default is not inspect.Parameter.empty}


def assert_signature_defaults(func, keys: dict, not_config=()):
    """Every defaulted parameter of ``func`` is either in ``keys`` (parameter -> dotted schema key) and
    defaults to that key's schema default, or named in ``not_config`` (no config key)."""
    name = getattr(func, "__qualname__", repr(func))
    defaults = keyword_defaults(func)
    assert set(defaults) == set(keys) | set(not_config), (
        f"{name}: parameters with defaults {sorted(defaults)} vs mapped {sorted(set(keys) | set(not_config))}")
    differ = {a: (defaults[a], schema_default(k)) for a, k in keys.items() if _plain(defaults[a]) != schema_default(k)}
    assert not differ, f"{name}: defaults differ from the schema's (parameter: (signature, schema)): {differ}"

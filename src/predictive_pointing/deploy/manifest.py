"""The bundle's ``manifest.json``: the contract a real-time computer implements from.

A bundle is one folder per controller: ``manifest.json`` plus the files it names (ONNX
models, weights), each with its SHA-256. The manifest is validated by the JSON schema
shipped with the package (``manifest.schema.json``, :data:`SCHEMA_PATH`); the meaning of
every field is in docs/bench.md. Only numpy, json and jsonschema are needed to read it.
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

from ..errors import CheckpointError

#: manifest format identifier and version (a reader accepts 1.x)
FORMAT = "predictive-pointing/controller-bundle"
SCHEMA_VERSION = "1.2"  # 1.2: the optional top-level "actuator" (the mirror's limits, docs/bench.md)
MANIFEST = "manifest.json"
SCHEMA_PATH = Path(__file__).resolve().parent / "manifest.schema.json"


@functools.lru_cache(maxsize=1)
def load_schema() -> dict:
    """The manifest's JSON schema (package data)."""
    try:
        return json.loads(SCHEMA_PATH.read_text())
    except OSError as exc:
        raise CheckpointError(f"{SCHEMA_PATH}: manifest schema not readable ({exc.strerror}); reinstall the package") from None


def validate_manifest(manifest: dict, origin: str = MANIFEST) -> dict:
    """Raise :class:`CheckpointError` naming ``origin`` and the first offending key; return ``manifest``."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(load_schema())
    errors = sorted(validator.iter_errors(manifest), key=lambda e: list(e.absolute_path))
    if errors:
        e = errors[0]
        where = ".".join(str(p) for p in e.absolute_path) or "(top level)"
        raise CheckpointError(f"{origin}: {where}: {e.message}")
    return manifest


def sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_entry(path: str | Path, role: str) -> dict:
    path = Path(path)
    return {"sha256": sha256(path), "bytes": path.stat().st_size, "role": role}


def read_bundle(bundle: str | Path, check_files: bool = True) -> tuple[dict, Path]:
    """``(manifest, bundle_dir)``: parse, validate and (``check_files``) verify every file's SHA-256."""
    bundle = Path(bundle)
    path = bundle / MANIFEST if bundle.is_dir() else bundle
    if not path.is_file():
        raise CheckpointError(f"{path}: no bundle manifest (run `predictive-pointing export` first)")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"{path}: not valid JSON ({exc})") from None
    validate_manifest(manifest, str(path))
    root = path.parent
    if check_files:
        for name, entry in manifest["files"].items():
            f = root / name
            if not f.is_file():
                raise CheckpointError(f"{path}: files.{name}: {f} is missing")
            if sha256(f) != entry["sha256"]:
                raise CheckpointError(f"{path}: files.{name}: SHA-256 differs from the manifest's (file changed?)")
    return manifest, root

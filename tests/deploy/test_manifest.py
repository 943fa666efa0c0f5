"""The manifest schema (package data) accepts exported bundles and names what is wrong in others."""

import copy
import json

import pytest

from predictive_pointing.deploy import manifest
from predictive_pointing.errors import CheckpointError
from tiny_bundle import CONTROLLERS, build


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    return build(tmp_path_factory.getbasetemp() / "deploy")


def test_schema_is_package_data():
    assert manifest.SCHEMA_PATH.is_file() and manifest.SCHEMA_PATH.parent.name == "deploy"
    assert manifest.load_schema()["properties"]["format"]["const"] == manifest.FORMAT


def test_exported_bundles_validate(tiny):
    _, res = tiny
    for c in CONTROLLERS:
        m, root = manifest.read_bundle(res / "export" / c)
        assert m["controller"] == c and m["schema_version"] == manifest.SCHEMA_VERSION
        assert [a["name"] for a in m["axes"]] == ["x", "y"] and m["axes"][0]["unit"] == "px"


def test_missing_and_wrong_keys_are_named(tiny):
    _, res = tiny
    m = json.loads((res / "export" / "linear" / "manifest.json").read_text())
    bad = copy.deepcopy(m)
    del bad["predictor"]
    with pytest.raises(CheckpointError, match="predictor"):
        manifest.validate_manifest(bad, "x.json")
    bad = copy.deepcopy(m)
    bad["sample_period_s"] = -1.0
    with pytest.raises(CheckpointError, match="sample_period_s"):
        manifest.validate_manifest(bad, "x.json")


def test_changed_file_is_refused(tiny, tmp_path):
    import shutil

    _, res = tiny
    dst = tmp_path / "patchmlp"
    shutil.copytree(res / "export" / "patchmlp", dst)
    with open(dst / "patchmlp.onnx", "ab") as fh:
        fh.write(b"\0")
    with pytest.raises(CheckpointError, match="SHA-256"):
        manifest.read_bundle(dst)

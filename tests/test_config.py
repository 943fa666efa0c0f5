import pytest
import yaml

from predictive_pointing.config import DEFAULT_CONFIG, load_config, load_schema, results_name, schema_default
from predictive_pointing.errors import ConfigError


def test_default_config_is_valid_and_has_paper_settings():
    cfg = load_config()
    assert cfg["model"]["window"] == 2000 and cfg["model"]["patch"] == 100
    assert cfg["model"]["horizon"] == 5 and cfg["model"]["epochs"] == 0  # the LS warm start as it is (docs/measurements/fast_workflow)
    assert cfg["control"]["delay_ms"] == 0.6 and cfg["control"]["mirror"] == {"f_hz": 200.0, "zeta": 0.35}
    assert cfg["data"]["synthetic"]["n_segments"] == 111
    assert results_name(cfg) == "synthetic"


def test_partial_json_config_gets_defaults():
    cfg = load_config('{"model": {"epochs": 2}}')
    assert cfg["model"]["epochs"] == 2 and cfg["model"]["window"] == 2000
    assert cfg["control"]["model_latency_ms"] == 0.3


@pytest.mark.parametrize(
    "text, key",
    [
        ('{"model": {"windw": 10}}', "key model:"),
        ('{"data": {"source": "ftp"}}', "key data.source:"),
        ('{"model": {"epochs": -1}}', "key model.epochs:"),
        ('{"control": {"pid": {"kp": "big"}}}', "key control.pid.kp:"),
        ('{"predictors": ["patchmlp", "crystal_ball"]}', "key predictors.1:"),
    ],
)
def test_bad_keys_and_values_name_the_key(text, key):
    with pytest.raises(ConfigError, match=key):
        load_config(text)


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_config("{model")


def test_every_default_key_is_commented():
    lines = [l for l in DEFAULT_CONFIG.read_text().splitlines() if l.strip() and not l.strip().startswith("#")]
    keyed = [l for l in lines if ":" in l and not l.rstrip().endswith(":")]
    uncommented = [l for l in keyed if "#" not in l]
    assert not uncommented, uncommented


def test_quick_config_is_valid():
    quick = yaml.safe_load((DEFAULT_CONFIG.parent / "quick.yaml").read_text())
    base = yaml.safe_load(DEFAULT_CONFIG.read_text())
    for section, values in quick.items():
        base[section].update(values) if isinstance(values, dict) else base.__setitem__(section, values)
    cfg = load_config(base)
    assert cfg["data"]["name"] == "quick"


def test_schema_default_of_a_key_is_the_schemas():
    model = load_schema()["properties"]["model"]["properties"]
    assert schema_default("model.window") == model["window"]["default"] == 2000
    assert schema_default("data.rodare.record") == 4034
    assert schema_default("control.relaxation.tol") == 1.0e-5


def test_schema_default_of_a_section_is_filled_like_a_loaded_config():
    """A section's default comes completed, exactly as load_config completes a missing section."""
    cfg = load_config({})
    assert schema_default("data.columns") == {"time": None, "x": None, "y": None}
    for key in ("data", "model", "control", "control_learning", "adaptive", "predictors"):
        assert schema_default(key) == cfg[key], key


def test_schema_default_is_a_fresh_copy():
    orders = schema_default("model.init_orders")
    orders.append(-1)
    assert -1 not in schema_default("model.init_orders")


@pytest.mark.parametrize(
    "key, message",
    [
        ("model.windw", "model.windw: not a key of the config schema"),
        ("nosuch", "nosuch: not a key"),
        ("model.window.size", "model.window.size: not a key"),
        ("control_learning.feedforward.epochs", "control_learning.feedforward.epochs: the config schema gives no default"),
    ],
)
def test_schema_default_of_an_unknown_key_names_it(key, message):
    with pytest.raises(ConfigError, match=message):
        schema_default(key)


def _leaves(node, prefix=""):
    """``{dotted key: value}`` of every non-mapping value of a nested dict."""
    out = {}
    for k, v in node.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_leaves(v, key + "."))
        else:
            out[key] = v
    return out


#: keys where config/config.yaml deliberately sets another value than the schema's default
CONFIG_YAML_OVERRIDES = {
    "diagnostics.line_hz": 67.7,  # the paper asks about its gantry line; a config without the key asks about none
}


def test_config_yaml_states_the_schemas_defaults():
    """Where config/config.yaml and the schema both give a value, they agree (else one of them drifted)."""
    stated = _leaves(yaml.safe_load(DEFAULT_CONFIG.read_text()))
    differ = {}
    for key, value in stated.items():
        try:
            default = schema_default(key)
        except ConfigError:  # the schema has no default there (e.g. an override-only key)
            continue
        if value != default:
            differ[key] = value
    assert differ == CONFIG_YAML_OVERRIDES
    assert len(stated) > 100  # the comparison covered the file


def test_results_name():
    assert results_name(load_config({})) == "synthetic"
    assert results_name(load_config({"data": {"source": "local", "path": "x"}})) == "local"
    assert results_name(load_config({"data": {"name": "twin_b"}})) == "twin_b"

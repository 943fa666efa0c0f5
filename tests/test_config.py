import pytest
import yaml

from predictive_pointing.config import DEFAULT_CONFIG, load_config, results_name
from predictive_pointing.errors import ConfigError


def test_default_config_is_valid_and_has_paper_settings():
    cfg = load_config()
    assert cfg["model"]["window"] == 2000 and cfg["model"]["patch"] == 100
    assert cfg["model"]["horizon"] == 5 and cfg["model"]["epochs"] == 6  # warm-started (docs/measurements/training_quality)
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
        ('{"model": {"epochs": 0}}', "key model.epochs:"),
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

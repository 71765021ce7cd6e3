"""config.load_config: schema, validation and overrides (one loader: docs/architecture.md, layers)."""

from __future__ import annotations

import pytest

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError


def test_defaults_load_and_every_estimate_has_range_and_provenance():
    cfg = load_config()
    for key, p in cfg.params.items():
        assert p.why, f"{key} has no provenance"
        if p.tag == "estimate" and isinstance(p.default, float):
            assert p.range is not None or p.limits is not None, f"{key}: estimate without a range"
            lo, hi = p.range or p.limits
            assert lo <= p.default <= hi


def test_overrides_and_aliases():
    cfg = load_config(overrides=["seat.mass=90", "speed_kmh=2", "vehicle.tyre.k=1e6"])
    assert cfg.seat.mass == 90.0
    assert cfg.operation.speed_kmh == 2.0
    assert cfg.vehicle.tyre.k == 1.0e6
    assert load_config().seat.mass == 85.0  # defaults untouched


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("seat.mas=1", "seat.mas"),
        ("seat.mass=-1", "seat.mass"),
        ("vehicle.mass.cab=0", "vehicle.mass.cab"),
        ("seat.k_s=abc", "seat.k_s"),
        ("run.model=4d", "run.model"),
        ("seat.nss.beta1=0.1", "c > |a - b|"),
        ("soil.drum.epsilon=0.5", "soil.drum.epsilon"),
        ("run.substeps=2.5", "run.substeps"),
        ("noequals", "key=value"),
    ],
)
def test_bad_values_name_the_key(override, needle):
    with pytest.raises(ConfigError) as info:
        load_config(overrides=[override])
    assert needle in str(info.value)


def test_user_file_unknown_key_and_bad_yaml(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("seat:\n  mass: 70\n")
    assert load_config(good).seat.mass == 70.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("seat:\n  masss: 70\n")
    with pytest.raises(ConfigError, match=r"seat\.masss"):
        load_config(bad)
    broken = tmp_path / "broken.yaml"
    broken.write_text("seat: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(broken)
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "missing.yaml")


def test_round_trip_and_digest(tmp_path):
    import yaml

    cfg = load_config(overrides=["seat.mass=95"])
    f = tmp_path / "resolved.yaml"
    f.write_text(yaml.safe_dump(cfg.to_dict()))
    again = load_config(f)
    assert again.digest() == cfg.digest()
    assert again.digest() != load_config().digest()


def test_config_pickles_for_worker_processes():
    import pickle

    cfg = load_config(overrides=["seat.mass=72"])
    again = pickle.loads(pickle.dumps(cfg))
    assert again.digest() == cfg.digest()
    assert again.seat.mass == 72.0
    assert pickle.loads(pickle.dumps(cfg.seat)).nss.alpha == cfg.seat.nss.alpha

"""The shared helpers: --config/--set arguments, the JSON sanitizer, the error line, comfort settings."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from compactor_ros.cli._args import add_config_args, cli_overrides, load_cli_config
from compactor_ros.comfort import ComfortAccumulator, ComfortSettings, comfort_settings, evaluate
from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError, error_line
from compactor_ros.jsonutil import json_safe


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_config_args(p)
    return p.parse_args(list(argv))


def test_set_items_apply_in_order_then_the_named_options(tmp_path) -> None:
    user = tmp_path / "user.yaml"
    user.write_text("seat:\n  mass: 70.0\n")
    a = _args("--config", str(user), "--set", "seat.mass=80", "--set", "seat.mass=90",
              "--set", "run.seed=4")
    assert load_cli_config(a).seat.mass == 90.0           # the user file, then --set, last one wins
    cfg = load_cli_config(a, {"seat.mass": 95.0})           # a named option beats --set
    assert cfg.seat.mass == 95.0 and cfg.run.seed == 4
    assert load_cli_config(_args("--config", str(user))).seat.mass == 70.0
    assert load_cli_config(_args()).seat.mass == load_config().seat.mass
    assert cli_overrides(_args("--set", "a.b=1e6")) == {"a.b": 1e6}


@pytest.mark.parametrize(("item", "needle"), [("seat.mass", "expected key=value"), ("=3", "empty key"),
                                               ("seat.nosuch=1", "seat.nosuch")])
def test_bad_set_items_name_the_item(item: str, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        load_cli_config(_args("--set", item))


def test_json_safe_gives_strict_json() -> None:
    doc = {"nan": math.nan, "inf": -math.inf, "f": np.float64(1.5), "i": np.int32(3), "b": np.bool_(True),
           "arr": np.array([1.0, np.nan]), "t": (1, (2.0, math.inf)), 7: "seven", "s": "x", "none": None}
    got = json_safe(doc)
    text = json.dumps(got, allow_nan=False)  # raises on NaN/inf or numpy types
    assert json.loads(text) == {"nan": None, "inf": None, "f": 1.5, "i": 3, "b": True, "arr": [1.0, None],
                                "t": [1, [2.0, None]], "7": "seven", "s": "x", "none": None}
    assert type(got["i"]) is int and type(got["b"]) is bool and type(got["f"]) is float


def test_error_line_is_one_line_without_a_doubled_prefix() -> None:
    line = error_line("compactor sim", ConfigError("seat.mass: bad\nmore"))
    assert line == "compactor sim: error: seat.mass: bad"
    assert error_line("plant", "plant: no clock") == "plant: error: no clock"


def test_comfort_settings_from_config_and_defaults() -> None:
    cfg = load_config(None, {"comfort.exposure_hours": 4.0, "comfort.running_method": "exponential",
                             "gravity": 9.80665})
    s = ComfortSettings.from_config(cfg)
    assert s.exposure_hours == 4.0 and s.running_method == "exponential" and s.gravity == 9.80665
    assert comfort_settings(cfg) == s and comfort_settings(s) is s
    x = np.sin(2 * np.pi * 2.0 * np.arange(20_000) / 1000.0)
    a = evaluate(x, 1000.0, cfg=cfg)
    b = evaluate(x, 1000.0, cfg=s)
    assert a.to_dict() == b.to_dict() and a.exposure_hours == 4.0 and a.mtvv == a.mtvv_exponential
    acc = ComfortAccumulator(1000.0, cfg=s)
    acc.add_block(x)
    assert acc.result().exposure_hours == 4.0
    # no settings: the ISO 2631-1 defaults, not a file
    d = ComfortSettings()
    assert (d.weighting, d.running_tau_s, d.exposure_hours, d.psd_segment_s) == ("Wk", 1.0, 8.0, 10.0)


def test_comfort_reads_no_configuration_file() -> None:
    code = ("import sys, numpy as np\nfrom compactor_ros.comfort import evaluate, ComfortAccumulator\n"
            "x = np.sin(np.arange(5000) * 0.05)\nevaluate(x, 100.0).to_dict()\n"
            "a = ComfortAccumulator(100.0)\na.add_block(x)\na.result()\n"
            "print('compactor_ros.config' in sys.modules, 'yaml' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False"]

"""Start-up import graph: what building the ``compactor`` parser and the light packages load (no timing).

Each check runs in a fresh interpreter and inspects ``sys.modules``; the times themselves are measured by
benchmarks/bench_startup.py.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("scipy", "numba", "matplotlib", "rclpy", "dask")


def _loaded(code: str) -> set[str]:
    """Top-level package names in ``sys.modules`` after running ``code`` in a fresh interpreter."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stdout.strip().splitlines()[-1]))


def test_building_the_cli_parser_loads_no_numerics_or_ros() -> None:
    """``compactor [CMD] --help``: argparse tables only; heavy modules load inside the command."""
    code = ("from compactor_ros.cli.main import build_parser\nbuild_parser()\nimport json, sys\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('compactor_ros.'))))")
    got = _loaded(code)
    assert not got & {*HEAVY, "numpy"}, sorted(got & {*HEAVY, "numpy"})
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    ours = json.loads(r.stdout.strip().splitlines()[-1])
    numeric = ("model", "sim", "control", "comfort", "sensing", "study", "nodes", "plots")
    assert not [m for m in ours if m.split(".")[1] in numeric], ours


@pytest.mark.parametrize("module", ["compactor_ros", "compactor_ros.errors", "compactor_ros.jsonutil",
                                    "compactor_ros.cli._args"])
def test_light_modules_stay_light(module: str) -> None:
    got = _loaded(f"import {module}")
    assert not got & {*HEAVY, "yaml"}, sorted(got & {*HEAVY, "yaml"})
    if module in ("compactor_ros", "compactor_ros.errors", "compactor_ros.cli._args"):
        assert "numpy" not in got


def test_comfort_evaluation_needs_no_scipy_or_numba() -> None:
    """The ISO 2631-1 evaluation is numpy only (comfort/dsp.py), so `compactor analyze` and every run's
    summary do not pay for scipy.signal's import."""
    got = _loaded("import numpy as np\nfrom compactor_ros.comfort import evaluate, ComfortAccumulator\n"
                  "x = np.sin(np.arange(3000) * 0.05)\nevaluate(x, 100.0).to_dict()\n"
                  "a = ComfortAccumulator(100.0)\na.add_block(x)\na.result().to_dict()")
    assert not got & {"scipy", "numba", "yaml"}, sorted(got & {"scipy", "numba", "yaml"})


def test_parser_builds_every_command() -> None:
    """No command is silently dropped: every name in COMMANDS has a subparser."""
    from compactor_ros.cli.main import COMMANDS, build_parser

    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)

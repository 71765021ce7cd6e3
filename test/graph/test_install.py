"""The package installs the ROS way and the pip way: declared dependencies, a fresh venv, the Python version.

Every third-party module that compactor_ros/ and launch/ import (at module level or inside a function) must
be declared in package.xml by its rosdep key and in setup.py by its pip name; every module the tests import,
as a test dependency. Then ``pip install`` of a copy of the repository into a new venv must give a
``compactor`` and a ``plant`` that start (README, "Installing elsewhere").
"""

from __future__ import annotations

import ast
import json
import os
import re
import runpy
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]

# import name -> (rosdep key, pip distribution). Where each key was found: ROS packages in rosdistro's
# jazzy/distribution.yaml (the ros-jazzy-* wheels on the package index carry the same packages); python3-*
# keys in rosdistro's rosdep/python.yaml (python3-rosbags-pip is a pip key there); the python3-*-pip keys
# that rosdistro lacks are defined in the repository's rosdep.yaml.
RUN = {
    "rclpy": ("rclpy", "ros-jazzy-rclpy"),
    "builtin_interfaces": ("builtin_interfaces", "ros-jazzy-builtin-interfaces"),
    "rcl_interfaces": ("rcl_interfaces", "ros-jazzy-rcl-interfaces"),
    "rosgraph_msgs": ("rosgraph_msgs", "ros-jazzy-rosgraph-msgs"),
    "std_msgs": ("std_msgs", "ros-jazzy-std-msgs"),
    "sensor_msgs": ("sensor_msgs", "ros-jazzy-sensor-msgs"),
    "geometry_msgs": ("geometry_msgs", "ros-jazzy-geometry-msgs"),
    "diagnostic_msgs": ("diagnostic_msgs", "ros-jazzy-diagnostic-msgs"),
    "std_srvs": ("std_srvs", "ros-jazzy-std-srvs"),
    "lifecycle_msgs": ("lifecycle_msgs", "ros-jazzy-lifecycle-msgs"),
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "numba": ("python3-numba", "numba"),
    "yaml": ("python3-yaml", "pyyaml"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "rosbags": ("python3-rosbags-pip", "rosbags"),
    "zstandard": ("python3-zstandard-pip", "zstandard"),
    "lz4": ("python3-lz4-pip", "lz4"),
}
# Not imported by our code but needed at run time: numba.pycc (python -m compactor_ros._native build).
RUN_INDIRECT = {"setuptools": ("python3-setuptools", "setuptools")}
# launch/compactor.launch.py: a full ROS install (the launch packages have no pip wheels); ros2launch is the
# `ros2 launch` verb.
LAUNCH = {"launch": "launch", "launch_ros": "launch_ros", "ament_index_python": "ament_index_python"}
LAUNCH_INDIRECT = ("ros2launch",)
# Optional at run time: only `--dask ADDRESS` uses it (a one-line error without it); the tests run that path.
OPTIONAL = {"dask": ("python3-dask-pip", "dask")}
# Imported only by tests (skfuzzy also by control/reference.py, the tests' independent fuzzy check).
TEST = {
    "pytest": ("python3-pytest", "pytest"),
    "mcap": ("python3-mcap-pip", "mcap"),
    "skfuzzy": ("python3-scikit-fuzzy-pip", "scikit-fuzzy"),
    "PIL": ("python3-pil", "pillow"),
}
TEST_INDIRECT = {
    "networkx": ("python3-networkx", "networkx"),  # skfuzzy.control imports it; scikit-fuzzy omits it
}
# The message packages' own runtime; nodes/_rosidl.py falls back to the normal import without it.
TRANSITIVE = {"rosidl_generator_py"}
# rosdep keys defined upstream in rosdistro (checked there; not checkable offline), the rest in rosdep.yaml.
UPSTREAM_PYTHON_KEYS = {"python3-numpy", "python3-scipy", "python3-numba", "python3-yaml",
                        "python3-matplotlib", "python3-setuptools", "python3-rosbags-pip", "python3-pytest",
                        "python3-pil", "python3-networkx"}


def _imports(*dirs: str) -> dict[str, set[str]]:
    """Third-party top-level modules imported anywhere in the files under ``dirs`` -> the files."""
    found: dict[str, set[str]] = {}
    # a script's sibling module (benchmarks/bench_speed.py imports bench_graph) is not a dependency
    local = {p.stem for d in dirs for p in (ROOT / d).rglob("*.py")}
    for d in dirs:
        for path in sorted((ROOT / d).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top not in sys.stdlib_module_names and top not in ("compactor_ros", "test", *local):
                        found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


def _package_xml() -> dict[str, set[str]]:
    root = ET.parse(ROOT / "package.xml").getroot()
    return {tag: {e.text.strip() for e in root.iter(tag)} for tag in ("exec_depend", "test_depend", "depend")}


def _setup_kwargs(monkeypatch) -> dict:
    """The keyword arguments setup.py passes to setuptools.setup (nothing is built)."""
    import setuptools

    got: dict = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kw: got.update(kw))
    monkeypatch.chdir(ROOT)
    runpy.run_path(str(ROOT / "setup.py"), run_name="__main__")
    return got


def _dist(req: str) -> str:
    """'ros-jazzy-rclpy[fastrtps]>=7.1' -> 'ros-jazzy-rclpy' (PEP 503 normalised)."""
    name = re.match(r"[A-Za-z0-9._-]+", req.strip()).group(0)
    return re.sub(r"[-_.]+", "-", name).lower()


def _dists(reqs) -> set[str]:
    return {_dist(r) for r in reqs}


def test_every_import_is_declared_for_rosdep_and_pip(monkeypatch) -> None:
    xml = _package_xml()
    kw = _setup_kwargs(monkeypatch)
    run_pip, extras = _dists(kw["install_requires"]), kw["extras_require"]
    known = {**RUN, **LAUNCH, **OPTIONAL, **TEST}.keys() | TRANSITIVE
    for mod, files in sorted(_imports("compactor_ros", "launch").items()):
        assert mod in known, f"{mod} (imported by {sorted(files)}) is in no dependency table: declare it"
    used = _imports("compactor_ros", "launch")
    for mod, (key, dist) in {**RUN, **RUN_INDIRECT}.items():
        if mod in RUN and mod not in used:
            continue  # a table entry ahead of its first import
        assert key in xml["exec_depend"], f"package.xml lacks <exec_depend>{key}</exec_depend> ({mod})"
        assert dist in run_pip, f"setup.py install_requires lacks {dist} ({mod})"
    for key in [*LAUNCH.values(), *LAUNCH_INDIRECT]:
        assert key in xml["exec_depend"], f"package.xml lacks <exec_depend>{key}</exec_depend> (launch file)"
    for key, dist in OPTIONAL.values():
        assert dist in _dists(extras["dask"]) and dist not in run_pip, f"{dist}: an extra, not a requirement"
        assert key in xml["test_depend"] and key not in xml["exec_depend"], key


def test_every_test_import_is_a_test_dependency(monkeypatch) -> None:
    xml = _package_xml()
    kw = _setup_kwargs(monkeypatch)
    run_pip, test_pip = _dists(kw["install_requires"]), _dists(kw["extras_require"]["test"])
    declared = {**RUN, **RUN_INDIRECT, **OPTIONAL, **TEST}
    for mod, files in sorted(_imports("test", "benchmarks").items()):
        assert mod in declared, f"{mod} (imported by {sorted(files)[:3]}) is undeclared"
    for mod, (key, dist) in {**TEST, **TEST_INDIRECT, **OPTIONAL}.items():
        assert key in xml["test_depend"], f"package.xml lacks <test_depend>{key}</test_depend> ({mod})"
        assert dist in test_pip and dist not in run_pip, f"setup.py extras_require['test'] lacks {dist}"


def test_rosdep_keys_are_upstream_or_defined_in_rosdep_yaml() -> None:
    """A key rosdep cannot resolve fails the whole `rosdep install`: each one is upstream or ours."""
    xml = _package_xml()
    ours = yaml.safe_load((ROOT / "rosdep.yaml").read_text(encoding="utf-8"))
    ros_names = {k for k, _ in RUN.values() if not k.startswith("python3-")} | set(LAUNCH.values()) | {
        "ros2launch"}
    pip_of = {key: dist for key, dist in [*RUN.values(), *RUN_INDIRECT.values(), *TEST.values(),
                                          *TEST_INDIRECT.values(), *OPTIONAL.values()]}
    for key in sorted(xml["exec_depend"] | xml["test_depend"] | xml["depend"]):
        if key in ros_names or key in UPSTREAM_PYTHON_KEYS:
            assert key not in ours, f"rosdep.yaml redefines the upstream key {key}"
            continue
        assert key in ours, f"rosdep key {key}: neither upstream nor defined in rosdep.yaml"
        assert key.endswith("-pip"), key
        for os_name in ("debian", "ubuntu"):
            pkgs = ours[key][os_name]["pip"]["packages"]
            assert _dist(pip_of[key]) == _dist(pkgs[0]), (key, pkgs)
    assert set(ours) <= xml["exec_depend"] | xml["test_depend"], "rosdep.yaml defines a key nothing uses"


def _python_range() -> tuple[tuple[int, int], tuple[int, int]]:
    """The README's 'CPython 3.A–3.B' (the pins install there) and setup.py's python_requires agree."""
    m = re.search(r"CPython 3\.(\d+)–3\.(\d+)", (ROOT / "README.md").read_text(encoding="utf-8"))
    assert m, "README: no 'CPython 3.A–3.B' sentence"
    lo, hi = (3, int(m.group(1))), (3, int(m.group(2)))
    req = re.search(r'python_requires=">=3\.(\d+)"', (ROOT / "setup.py").read_text(encoding="utf-8"))
    assert req and int(req.group(1)) == lo[1], "setup.py python_requires and the README disagree"
    return lo, hi


def test_this_python_is_a_supported_one() -> None:
    lo, hi = _python_range()
    print(f"Python {sys.version.split()[0]} ({sys.executable})")
    assert lo <= sys.version_info[:2] <= hi, f"Python {sys.version_info[:2]} outside the README's {lo}-{hi}"


def _copy_repo(dst: Path) -> Path:
    skip = shutil.ignore_patterns(".git", ".venv", "build", "install", "log", "bags", "*.egg-info",
                                  "__pycache__", ".pytest_cache", ".ruff_cache", "reproduction",
                                  "calibration", "*.nbi", "*.nbc")
    shutil.copytree(ROOT, dst, ignore=skip)
    return dst


def _constraints(path: Path) -> Path:
    """requirements.txt as pip constraints (no extras allowed there): the fresh venv gets the tested pins."""
    lines = []
    for line in (ROOT / "requirements.txt").read_text(encoding="utf-8").splitlines():
        req = line.split("#", 1)[0].strip()
        if req:
            lines.append(re.sub(r"\[[^\]]*\]", "", req))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.mark.slow
def test_pip_install_into_a_fresh_venv_gives_working_commands(tmp_path: Path) -> None:
    src = _copy_repo(tmp_path / "src")
    venv = tmp_path / "venv"
    env = {**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1", "ROS_LOG_DIR": str(tmp_path / "roslog"),
           "COMPACTOR_NATIVE_DIR": str(tmp_path / "native"),  # none built there: numba's JIT runs them
           "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "MPLBACKEND": "Agg"}
    env.pop("PYTHONPATH", None)
    env.pop("VIRTUAL_ENV", None)
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    pip = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "-c",
                          str(_constraints(tmp_path / "constraints.txt")), str(src)],
                         capture_output=True, text=True, env=env, timeout=900)
    t_install = time.monotonic() - t0
    assert pip.returncode == 0, pip.stderr[-3000:]
    print(f"fresh venv + pip install: {t_install:.1f} s")

    sim = subprocess.run([str(venv / "bin" / "compactor"), "sim", "--duration", "1", "--json"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert sim.returncode == 0, sim.stderr[-2000:]
    got = json.loads(sim.stdout)
    assert got["duration_s"] == 1.0 and got["samples"] == round(got["duration_s"] * got["fs_hz"])
    # the installed package computes what the development environment computes from the same sources
    ref = subprocess.run([sys.executable, "-m", "compactor_ros.cli.main", "sim", "--duration", "1", "--json"],
                         capture_output=True, text=True, env=env, cwd=src, timeout=300)
    assert ref.returncode == 0, ref.stderr[-2000:]
    want = json.loads(ref.stdout)
    clock = {"wall_s", "real_time_factor"}
    assert {k: got[k] for k in got.keys() - clock} == {k: want[k] for k in want.keys() - clock}

    plant = subprocess.run([str(venv / "bin" / "plant"), "--help"], capture_output=True, text=True, env=env,
                           cwd=tmp_path, timeout=120)
    assert plant.returncode == 0, plant.stderr[-2000:]
    assert plant.stdout.startswith("usage: plant")

    # every module of the installed package imports (the lazily imported extras aside, covered above)
    code = ("import importlib, pkgutil, compactor_ros; "
            "[importlib.import_module(m.name) for m in pkgutil.walk_packages(compactor_ros.__path__, "
            "'compactor_ros.')]; print(compactor_ros.__file__)")
    imp = subprocess.run([str(venv / "bin" / "python"), "-c", code], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)
    assert imp.returncode == 0, imp.stderr[-2000:]
    assert imp.stdout.strip().startswith(str(venv)), imp.stdout  # the installed copy, not the work tree

"""The colcon route: build a copy of the package, run the installed executables from there."""

from __future__ import annotations

import os
import py_compile
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / "colcon"
NODES = ("plant", "controller", "metrics", "recorder")


def test_launch_file_compiles(tmp_path: Path) -> None:
    """No launch wheels here: the launch file can only be checked for syntax."""
    py_compile.compile(str(ROOT / "launch" / "compactor.launch.py"), cfile=str(tmp_path / "l.pyc"),
                       doraise=True)


@pytest.mark.graph
@pytest.mark.skipif(not COLCON.is_file(), reason="colcon-core/colcon-ros not installed in this environment")
def test_colcon_build_installs_runnable_nodes(tmp_path: Path) -> None:
    src = tmp_path / "src" / "compactor_ros"
    src.mkdir(parents=True)
    for name in ("package.xml", "setup.py", "setup.cfg"):
        shutil.copy(ROOT / name, src / name)
    for name in ("resource", "compactor_ros", "config", "launch"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ)
    env["PATH"] = f"{COLCON.parent}{os.pathsep}{env.get('PATH', '')}"
    build = subprocess.run(
        [str(COLCON), "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(tmp_path / "src"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    lib = tmp_path / "install" / "compactor_ros" / "lib" / "compactor_ros"
    for n in NODES:
        assert (lib / n).is_file() and os.access(lib / n, os.X_OK), n  # where `ros2 run` looks
    share = tmp_path / "install" / "compactor_ros" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "compactor_ros").is_file()
    assert (share / "compactor_ros" / "config" / "graph.yaml").is_file()
    assert (share / "compactor_ros" / "launch" / "compactor.launch.py").is_file()
    setup = tmp_path / "install" / "setup.sh"
    # from the installed tree (after sourcing setup.sh): --help, then a short free-running plant run
    script = (
        f". {setup}\n"
        f"{lib / 'plant'} --help || exit 11\n"
        f"{lib / 'plant'} --ros-args -p 'overrides:=[run.seat=passive,run.model=1d,run.duration_s=1.0,"
        "run.warmup_s=0.0]' -p progress_period:=0.0 || exit 12\n"
        "python3 -c 'import compactor_ros; print(\"MODULE\", compactor_ros.__file__)'\n"
    )
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    run = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    assert "ROS 2 node 'plant'" in run.stdout and "reply_timeout" in run.stdout
    assert '"steps": 1000' in out  # 1 s at 1 kHz, finished
    assert f"MODULE {tmp_path}" in out, out[-600:]  # the installed copy, not the source tree

"""The colcon route: build a copy of the package, run the installed executables from there."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / "colcon"
NODES = ("plant", "controller", "metrics", "recorder")


class _Recorded:
    """A stand-in for a launch / launch_ros action: keeps its constructor arguments."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict) -> str:
        return context[self.name]


def _stub_launch_modules(monkeypatch) -> None:
    """The launch wheels do not exist for pip: minimal stand-ins that record what the file declares."""
    mods = {
        "launch": {"LaunchDescription": _Recorded},
        "launch.actions": {n: type(n, (_Recorded,), {}) for n in
                           ("DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler")},
        "launch.event_handlers": {"OnProcessExit": _Recorded, "OnProcessStart": _Recorded},
        "launch.events": {"Shutdown": _Recorded, "matches_action": lambda action: ("matches", action)},
        "launch.substitutions": {"LaunchConfiguration": _LaunchConfiguration},
        "launch_ros": {}, "launch_ros.actions": {"LifecycleNode": type("LifecycleNode", (_Recorded,), {})},
        "launch_ros.event_handlers": {"OnStateTransition": _Recorded},
        "launch_ros.events": {}, "launch_ros.events.lifecycle": {"ChangeState": _Recorded},
        "ament_index_python": {},
        "ament_index_python.packages": {"get_package_share_directory": lambda pkg: str(ROOT)},
    }
    for name, attrs in mods.items():
        m = types.ModuleType(name)
        for k, v in attrs.items():
            setattr(m, k, v)
        monkeypatch.setitem(sys.modules, name, m)


def _launch_nodes(monkeypatch, context: dict) -> dict[str, dict]:
    """Run the launch file's description on ``context`` (launch arguments); its Node actions by name."""
    _stub_launch_modules(monkeypatch)
    spec = importlib.util.spec_from_file_location("compactor_launch", ROOT / "launch" / "compactor.launch.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    actions = ld.args[0]
    declared = {a.args[0]: a.kwargs["default_value"] for a in actions
                if type(a).__name__ == "DeclareLaunchArgument"}
    fn = next(a for a in actions if type(a).__name__ == "OpaqueFunction").kwargs["function"]
    out = fn({**declared, **context})
    nodes = {}
    # every node is managed: configured when its process starts, activated when it is inactive
    handlers = [a.args[0] for a in out if type(a).__name__ == "RegisterEventHandler"]
    for a in out:
        if type(a).__name__ != "LifecycleNode":
            continue
        on_start = [h for h in handlers if h.kwargs.get("target_action") is a and "on_start" in h.kwargs]
        on_inactive = [h for h in handlers if h.kwargs.get("target_lifecycle_node") is a]
        assert len(on_start) == 1 and len(on_inactive) == 1
        assert on_inactive[0].kwargs["goal_state"] == "inactive"
        for h, want in ((on_start[0].kwargs["on_start"][0], 1), (on_inactive[0].kwargs["entities"][0], 3)):
            ev = h.kwargs["event"].kwargs  # TRANSITION_CONFIGURE = 1, TRANSITION_ACTIVATE = 3
            assert ev["lifecycle_node_matcher"] == ("matches", a) and ev["transition_id"] == want
        params: dict = {}
        files = []
        for p in a.kwargs["parameters"]:
            if isinstance(p, dict):
                params.update(p)
            else:
                files.append(str(p))
        nodes[a.kwargs["name"]] = {"executable": a.kwargs["executable"], "params": params, "files": files,
                                   "remaps": dict(a.kwargs.get("remappings") or [])}
    assert any(type(a).__name__ == "RegisterEventHandler" for a in out)  # ends with the plant
    return nodes


def _run_nodes(monkeypatch, cfg, bag: Path, **kw) -> dict[str, dict]:
    """The command lines `compactor run` starts for ``cfg`` (processes faked: nothing is run)."""
    import compactor_ros.cli.run as run_mod

    started: list[list[str]] = []

    class FakePopen:
        def __init__(self, cmd, **_kw) -> None:
            started.append(list(cmd))
            self.pid, self.returncode = 1, 0

        def poll(self) -> int:
            return 0

        def wait(self, timeout=None) -> int:
            return 0

        def send_signal(self, sig) -> None:
            pass

    monkeypatch.setattr(run_mod.subprocess, "Popen", FakePopen)
    run_mod.run_graph(cfg, bag, quiet=True, analyze=False, keep_logs=True, **kw)  # keeps its config file
    nodes = {}
    for cmd in started:
        exe = Path(cmd[0]).name
        rest = cmd[cmd.index("--ros-args") + 1:]
        params: dict = {}
        files, remaps = [], {}
        for flag, item in zip(rest[::2], rest[1::2], strict=True):
            if flag == "--params-file":
                files.append(item)
            elif flag == "-p":
                k, _, v = item.partition(":=")
                params[k] = yaml.safe_load(v) if v else ""
                if params[k] == [""]:  # an empty string array on the command line (nodes/graph.py _value)
                    params[k] = []
            elif flag == "-r":
                a, _, b = item.partition(":=")
                remaps[a] = b
        nodes[exe] = {"executable": exe, "params": params, "files": files, "remaps": remaps}
    return nodes


@pytest.mark.parametrize(("seat", "hil"), [("sac+nss", ""), ("passive", ""), ("sac+nss", "ours"),
                                         ("sac+nss", "external")])
def test_launch_file_starts_the_graph_of_compactor_run(monkeypatch, tmp_path: Path, seat: str,
                                                       hil: str) -> None:
    """The launch file's nodes, parameters, params files and remappings equal `compactor run`'s, also for
    `--realtime` (`realtime:=true`) with our controller or an external one (`controller:=external`)."""
    from compactor_ros.config import load_config

    scenario = {"model": "2d", "seat": seat, "duration": "4.0", "warmup": "1.5", "seed": "3"}
    if hil:
        scenario.update(realtime="true", controller=hil)
    launch = _launch_nodes(monkeypatch, {**scenario, "bag": str(tmp_path / "lbag"),
                                         "summary_path": str(tmp_path / "s.json")})
    cfg = load_config(None, ["run.model=2d", f"run.seat={seat}", "run.duration_s=4.0", "run.warmup_s=1.5",
                             "run.seed=3"])
    from compactor_ros.cli.run import GraphHooks

    run = _run_nodes(monkeypatch, cfg, tmp_path / "rbag", realtime=bool(hil),
                     hooks=GraphHooks(without=("controller",) if hil == "external" else ()))
    assert list(launch) == list(run)  # the same nodes, started in the same order
    assert ("controller" in run) == (seat == "sac+nss" and hil != "external")
    assert run["plant"]["params"].get("realtime", False) is bool(hil)
    paths = {"config_path", "bag_path", "summary_path"}  # files of each run: compared by content/kind
    for name in run:
        lo, ro = launch[name], run[name]
        assert lo["executable"] == ro["executable"] == name
        assert lo["remaps"] == ro["remaps"]
        assert [Path(f).resolve() for f in lo["files"]] == [Path(f).resolve() for f in ro["files"]]
        assert set(lo["params"]) == set(ro["params"]), name
        for k, v in ro["params"].items():
            if k not in paths:
                assert lo["params"][k] == v, (name, k)
        # one resolved configuration, the same for both (the controller, and every node of a real-time run,
        # take it from the plant's /run/config)
        own_config = name == "plant" or (name != "controller" and not hil)
        assert ("config_path" in ro["params"]) == own_config, name
        if "config_path" in ro["params"]:
            assert yaml.safe_load(Path(lo["params"]["config_path"]).read_text()) == \
                yaml.safe_load(Path(ro["params"]["config_path"]).read_text())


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
    for name in ("graph.yaml", "nodes.yaml", "compactor.yaml"):
        assert (share / "compactor_ros" / "config" / name).is_file(), name
    assert (share / "compactor_ros" / "launch" / "compactor.launch.py").is_file()
    setup = tmp_path / "install" / "setup.bash"  # colcon-bash (requirements.txt)
    assert setup.is_file() and (tmp_path / "install" / "setup.sh").is_file()
    # from the installed tree (after sourcing setup.bash): --help, then a short free-running plant run
    script = (
        f"source {setup}\n"
        f"{lib / 'plant'} --help || exit 11\n"
        f"{lib / 'plant'} --ros-args -p autostart:=true -p model:=1d -p seat:=passive -p duration_s:=1.0 "
        "-p warmup_s:=0.0 -p discovery_s:=0.0 -p progress_period:=0.0 || exit 12\n"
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

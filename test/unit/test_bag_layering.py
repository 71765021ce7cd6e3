"""Layering of the bag I/O: bag/ needs no ROS, the player and ``compactor play`` do not import each other,
and there is one bag reader (the player has no MCAP/sqlite code of its own)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import compactor_ros

PKG = Path(compactor_ros.__file__).resolve().parent


def _imports(path: Path) -> set[str]:
    """Every module a file imports (top level or inside functions), absolute names."""
    out: set[str] = set()
    for n in ast.walk(ast.parse(path.read_text())):
        if isinstance(n, ast.Import):
            out |= {a.name for a in n.names}
        elif isinstance(n, ast.ImportFrom) and n.module:
            out.add(n.module)
    return out


def test_bag_package_imports_no_ros() -> None:
    for f in sorted((PKG / "bag").glob("*.py")):
        ros = {m for m in _imports(f) if m.split(".")[0] in {"rclpy", "rosidl_runtime_py", "rosbag2_py"}
               or m.startswith("compactor_ros.nodes")}
        assert not ros, f"{f.name} imports {ros}"
    # and importing it for real pulls no rclpy in (a fresh interpreter)
    code = ("import sys, compactor_ros.bag, compactor_ros.bag.playback, compactor_ros.bag.rig_samples, "
            "compactor_ros.cli.play; print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "False"


def test_play_parser_and_light_bag_modules_load_no_reader() -> None:
    """``compactor play --help`` and the nodes' CDR/QoS imports stay cheap: no mcap, numpy or reader."""
    code = ("import sys, argparse, compactor_ros.cli.play as p, compactor_ros.bag.cdr\n"
            "import compactor_ros.bag.schema\n"
            "p.add_arguments(argparse.ArgumentParser())\n"
            "heavy = ('mcap', 'mcap_ros2', 'numpy', 'rosbags')\n"
            "got = {m for m in sys.modules if m.split('.')[0] in heavy\n"
            "       or m in ('compactor_ros.bag.reader', 'compactor_ros.bag.storage')}\n"
            "print(sorted(got))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "[]"


def test_no_import_cycle_between_play_command_and_player_node() -> None:
    player = _imports(PKG / "nodes" / "player_node.py")
    assert not {m for m in player if m.startswith("compactor_ros.cli")}, player
    play = _imports(PKG / "cli" / "play.py")
    assert "compactor_ros.nodes.player_node" in play  # the command runs the node, one direction only


def test_player_reads_bags_only_through_the_bag_package() -> None:
    player = _imports(PKG / "nodes" / "player_node.py")
    assert not {m for m in player if m.split(".")[0] in {"mcap", "mcap_ros2", "rosbags", "sqlite3"}}, player
    assert "compactor_ros.bag.playback" in player

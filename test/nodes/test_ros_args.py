"""ROS arguments of the node executables: bad ones are one line and exit 2, one params file serves the graph.

rcl parses the command line and rclpy validates the parameters: what is asserted is the outcome's shape (one
line ``<node>: error: ...`` naming the bad argument, file or parameter, exit 2, nothing else on stderr), not
the wording of rcl's or rclpy's reason. Process tests start the installed console scripts as a user does
(bounded timeouts, every process stopped by its PID); the cheaper checks run in-process on a private rclpy
context (``declare`` on a plain node).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from compactor_ros.catalogue import SEATS  # noqa: E402
from compactor_ros.errors import ConfigError  # noqa: E402
from compactor_ros.nodes import init_ros  # noqa: E402
from compactor_ros.nodes._params import TABLE, RosParam, declare, usage, validate  # noqa: E402
from compactor_ros.nodes._rosargs import (  # noqa: E402
    parse_ros_args,
    pattern_matches,
    split_ros_args,
    use_ros_args,
)
from test.nodes._procs import MANAGED, NodeProc, logs, with_autostart  # noqa: E402

BIN = Path(sys.executable).parent
NODES = ("plant", "controller", "metrics", "recorder")


def _run(argv: list[str], timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    if argv[0] in MANAGED and "--help" not in argv and "-h" not in argv:  # by hand: configure at once
        argv = [argv[0], *with_autostart(argv[1:])]
    return subprocess.run([str(BIN / argv[0]), *argv[1:]], capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ), stdin=subprocess.DEVNULL)


def _one_line(r: subprocess.CompletedProcess[str]) -> str:
    """The one non-empty stderr line of a node refusing its arguments (nothing else: no traceback, no log
    line of rcl's own such as "[rcl]: Failed to parse global arguments")."""
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    return lines[0]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("params")
    texts = {
        "bad_yaml": "/**:\n  ros__parameters: {duration_s: [\n",
        "flat": "duration_s: 5.0\nbag_path: b\n",                      # no node section at all
        "list": "- duration_s\n- 5.0\n",
        "no_node": "ros__parameters:\n  duration_s: 5.0\n",
        "typo": "/**:\n  ros__parameters:\n    duraton_s: 5.0\n",
    }
    out = {}
    for k, v in texts.items():
        out[k] = d / f"{k}.yaml"
        out[k].write_text(v)
    return out


#: Malformed ROS arguments: (id, arguments after --ros-args (FILE:<key> = that params file), what the line
#: must name: the bad argument or file, as the user wrote it).
BAD_ARGS = [
    ("missing_file", ["--params-file", "/nonexistent.yaml"], ["/nonexistent.yaml"]),
    ("invalid_yaml", ["--params-file", "FILE:bad_yaml"], ["bad_yaml.yaml"]),
    ("no_node_sections", ["--params-file", "FILE:flat"], ["flat.yaml"]),
    ("top_level_list", ["--params-file", "FILE:list"], ["list.yaml"]),
    ("params_without_node", ["--params-file", "FILE:no_node"], ["no_node.yaml"]),
    ("dangling_p", ["-p"], [" -p "]),
    ("dangling_r", ["-r"], [" -r "]),
    ("dangling_params_file", ["--params-file"], ["--params-file"]),
    ("dangling_param", ["--param"], ["--param"]),
    ("dangling_remap", ["--remap"], ["--remap"]),
    ("malformed_p", ["-p", "foo"], ["-p foo"]),
    ("malformed_r", ["-r", "foo"], ["-r foo"]),
    ("malformed_param", ["--param", "foo"], ["--param foo"]),
    ("malformed_remap", ["--remap", "foo"], ["--remap foo"]),
    ("relative_namespace", ["-r", "__ns:=m1"], ["__ns:=m1"]),
    ("unknown_flag", ["--bogus"], ["--bogus"]),
]


@pytest.mark.parametrize("node", NODES)
@pytest.mark.parametrize("args,needles", [pytest.param(a, n, id=i) for i, a, n in BAD_ARGS])
def test_bad_ros_argument_is_one_line_exit_2(files, node: str, args: list[str], needles: list[str]) -> None:
    argv = [str(files[a[5:]]) if a.startswith("FILE:") else a for a in args]
    r = _run([node, "--ros-args", *argv], timeout=30.0)
    assert r.returncode == 2, (r.returncode, r.stderr)
    line = _one_line(r)
    assert line.startswith(f"{node}: error: "), line
    for n in needles:
        assert n in line, line
    assert r.stdout == "", r.stdout


@pytest.mark.parametrize("node", NODES)
def test_help_still_works(node: str) -> None:
    r = _run([node, "--help"], timeout=30.0)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: {node} ") and "Traceback" not in r.stderr


@pytest.mark.parametrize("node", NODES)
def test_stray_argument_is_refused(node: str) -> None:
    """rcl would take ``a:=b`` outside --ros-args as a deprecated remapping and log a warning of its own."""
    r = _run([node, "a:=b"], timeout=30.0)
    assert r.returncode == 2, r.stderr
    assert "unrecognized arguments: a:=b" in _one_line(r)


@pytest.mark.parametrize("node", NODES)
def test_wildcard_typo_is_refused_with_a_suggestion(files, node: str) -> None:
    r = _run([node, "--ros-args", "--params-file", str(files["typo"])], timeout=30.0)
    assert r.returncode == 2, r.stderr
    line = _one_line(r)
    assert "unknown parameter 'duraton_s'" in line and "did you mean 'duration_s'" in line, line
    assert "typo.yaml, section /**" in line, line


@pytest.mark.parametrize("remap", ["/seat/suspension:=/run/status", "seat/suspension:=run/status"])
def test_remap_joining_two_own_topics_of_different_types(remap: str) -> None:
    """Not rmw's multi-line 'error state is being overwritten' dump: one line naming both parameters."""
    r = _run(["controller", "--ros-args", "-r", remap], timeout=30.0)
    assert r.returncode == 2, r.stderr
    line = _one_line(r)
    for n in ("topics.suspension", "topics.status", "/run/status", "sensor_msgs/msg/JointState",
              "diagnostic_msgs/msg/DiagnosticArray", "type mismatch"):
        assert n in line, line


def test_out_of_range_is_one_line_naming_the_parameter_and_its_range() -> None:
    """rclpy's descriptor range refuses it: one line with the parameter, the value and both bounds."""
    r = _run(["plant", "--ros-args", "-p", "duration_s:=2000000.0"], timeout=30.0)
    assert r.returncode == 2, r.stderr
    line = _one_line(r)
    assert line.startswith("plant: error: "), line
    for n in ("duration_s", "2000000.0", "-1.0", "1000000.0"):  # the table's range [-1.0, 1e6]
        assert n in line, line


def test_integer_literal_for_a_double_parameter_runs(tmp_path: Path) -> None:
    r = _run(["plant", "--ros-args", "-p", "duration_s:=5", "-p", "warmup_s:=0", "-p", "model:=1d",
              "-p", "seat:=passive", "-p", "discovery_s:=0", "-p", "progress_period:=0",
              "-p", f"summary_path:={tmp_path / 'plant.json'}"], timeout=120.0)
    assert r.returncode == 0, r.stderr
    assert '"steps": 5000' in (tmp_path / "plant.json").read_text()


@pytest.mark.graph
def test_one_wildcard_params_file_for_the_whole_graph(tmp_path: Path) -> None:
    """``/**:`` with keys of several nodes, given to all four: each takes its own, ignores the others'."""
    bag, summary = tmp_path / "bag", tmp_path / "s.json"
    f = tmp_path / "graph.yaml"
    f.write_text("/**:\n  ros__parameters:\n"
                 f"    duration_s: 2\n    warmup_s: 0.5\n    bag_path: {bag}\n    summary_path: {summary}\n"
                 "    deflection_source: sensor\n    progress_period: 0.0\n")
    common = ["--ros-args", "--params-file", str(f)]
    # the controller accepts it too (then waits for a plant's configuration; stopped by its PID: exit 0)
    ctl = NodeProc("controller", common, tmp_path)
    try:
        assert ctl.wait_for_line("waiting for the plant's configuration", 60.0), ctl.stderr
        ctl.signal(signal.SIGINT)
        assert ctl.wait(30.0) == 0, ctl.stderr
    finally:
        ctl.stop()
    procs = {n: NodeProc(n, common, tmp_path) for n in ("recorder", "metrics")}
    try:
        for n, p in procs.items():
            assert p.wait_for_line("run/config", 60.0), (n, p.stderr)
        procs["plant"] = NodeProc("plant", [*common, "-p", "model:=1d", "-p", "seat:=passive"], tmp_path)
        codes = {n: p.wait(120.0) for n, p in reversed(procs.items())}
        err = {n: p.stderr for n, p in procs.items()}
    finally:
        for p in procs.values():
            p.stop()
    assert codes == {"plant": 0, "metrics": 0, "recorder": 0}, (codes, logs(err))
    for n, e in err.items():
        assert "Traceback" not in e and ": error:" not in e and "[ERROR]" not in e, (n, e)
    for n in ("metrics", "recorder"):  # the plant discovered them (and paced on them)
        assert f"found node {n}" in err["plant"], err["plant"]
    assert "running 1d / passive: 2500 steps" in err["plant"], err["plant"]
    assert bag.is_dir() and f"bag {bag} closed" in err["recorder"], err["recorder"]
    assert summary.is_file()  # summary_path: a key of plant and metrics, both took it


# ----------------------------------------------------------------------------- in-process (cheaper)
class ArgsNode:
    """Plain rclpy nodes on a private context initialised with a command line, as spin_main does."""

    def __init__(self) -> None:
        self.made: list[tuple[object, Node]] = []

    def node(self, kind: str, args: list[str]) -> Node:
        argv = [kind, "--ros-args", *args]
        ctx = rclpy.context.Context()
        use_ros_args(init_ros(argv, kind, context=ctx), ctx)
        node = Node(kind, context=ctx)
        self.made.append((ctx, node))
        return node

    def __call__(self, kind: str, args: list[str]) -> dict:
        return declare(self.node(kind, args), kind)

    def close(self) -> None:
        use_ros_args(None)
        for ctx, node in self.made:
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)


@pytest.fixture
def args_node() -> Iterator[ArgsNode]:
    a = ArgsNode()
    try:
        yield a
    finally:
        a.close()


def _yaml(tmp_path: Path, text: str, name: str = "p.yaml") -> str:
    f = tmp_path / name
    f.write_text(text)
    return str(f)


GRAPH_KEYS = ("  ros__parameters:\n    duration_s: 5.0\n    bag_path: b\n    summary_path: s.json\n"
              "    deflection_source: sensor\n")


@pytest.mark.parametrize("section", ["/**", "/*"])
@pytest.mark.parametrize("kind", NODES)
def test_wildcard_section_keys_of_other_nodes_are_ignored(args_node, tmp_path: Path, kind: str,
                                                          section: str) -> None:
    v = args_node(kind, ["--params-file", _yaml(tmp_path, f"{section}:\n{GRAPH_KEYS}")])
    own = {p.name for p in TABLE[kind]}
    expect = {"duration_s": 5.0, "bag_path": "b", "summary_path": "s.json", "deflection_source": "sensor"}
    for k, val in expect.items():
        if k in own:
            assert v[k] == val, (kind, k)


def test_wildcard_of_a_namespace(args_node, tmp_path: Path) -> None:
    f = _yaml(tmp_path, f"/m1/*:\n{GRAPH_KEYS}")
    assert args_node("recorder", ["-r", "__ns:=/m1", "--params-file", f])["bag_path"] == "b"
    assert args_node("recorder", ["--params-file", f])["bag_path"] == ""  # not in /m1: not for it


@pytest.mark.parametrize("section,ns", [("controller", ""), ("/controller", ""), ("/m1/controller", "/m1"),
                                        ("/**/controller", "/m1")])
def test_section_naming_this_node_refuses_another_nodes_key(args_node, tmp_path: Path, section: str,
                                                            ns: str) -> None:
    f = _yaml(tmp_path, f"{section}:\n{GRAPH_KEYS}")
    args = ["--params-file", f, *(["-r", f"__ns:={ns}"] if ns else [])]
    with pytest.raises(ConfigError, match=rf"p.yaml, section {re.escape(section)}: bag_path is a "
                                          r"parameter of recorder, not of controller"):
        args_node("controller", args)


def test_p_refuses_another_nodes_key(args_node) -> None:
    with pytest.raises(ConfigError, match=r"-p 'bag_path:=b': bag_path is a parameter of recorder, not of "
                                          r"controller$"):
        args_node("controller", ["-p", "bag_path:=b"])
    with pytest.raises(ConfigError, match=r"summary_path is a parameter of plant and metrics, not of "
                                          r"recorder"):
        args_node("recorder", ["-p", "recorder:summary_path:=s.json"])


def test_unknown_key_in_a_wildcard_section_is_refused(args_node, tmp_path: Path) -> None:
    f = _yaml(tmp_path, "/**:\n  ros__parameters:\n    duraton_s: 5.0\n")
    with pytest.raises(ConfigError, match=r"section /\*\*: unknown parameter 'duraton_s' \(did you mean "
                                          r"'duration_s'\?\)"):
        args_node("metrics", ["--params-file", f])
    with pytest.raises(ConfigError, match=r"unknown parameter 'bag_pth'"):
        args_node("controller", ["-p", "bag_pth:=x"])


def test_keys_given_in_code_are_rclpys(ctx, tmp_path: Path) -> None:
    """Keys given in code (``cli_args``, ``parameter_overrides``), not on the command line spin_main checked:
    rclpy applies and checks the declared ones and ignores the others (rclpy tells no one where they came
    from); the other nodes' keys of the wildcard section are ignored, the recorder's own taken."""
    f = _yaml(tmp_path, f"/**:\n{GRAPH_KEYS}")
    node = Node("recorder", context=ctx.context, cli_args=["--ros-args", "--params-file", f])
    ctx.nodes.append(node)
    v = declare(node, "recorder")
    assert v["bag_path"] == "b" and not node.has_parameter("deflection_source")
    node = Node("recorder", context=ctx.context, parameter_overrides=[Parameter("chunk_size", value=10)])
    ctx.nodes.append(node)
    with pytest.raises(ConfigError, match=r"^recorder: .*chunk_size"):  # below the range [4096, 2^28]
        declare(node, "recorder")


def test_integer_literals_for_doubles(args_node, tmp_path: Path) -> None:
    node = args_node.node("plant", ["-p", "duration_s:=5", "-p", "max_lead_steps:=300.0"])
    v = declare(node, "plant")
    assert v["duration_s"] == 5.0 and isinstance(v["duration_s"], float)
    assert v["max_lead_steps"] == 300 and isinstance(v["max_lead_steps"], int)
    d = node.describe_parameter("duration_s")  # declared as the table types it, range and read-only kept
    assert d.type == ParameterType.PARAMETER_DOUBLE and d.read_only and d.floating_point_range
    assert node.describe_parameter("max_lead_steps").type == ParameterType.PARAMETER_INTEGER
    f = _yaml(tmp_path, "/**:\n  ros__parameters:\n    duration_s: 5\n    reply_timeout: 2\n")
    v = args_node("plant", ["--params-file", f])
    assert (v["duration_s"], v["reply_timeout"]) == (5.0, 2.0)


@pytest.mark.parametrize("rule,needles", [
    ("reply_timeout:=100", ["reply_timeout", "100", "0.001", "60.0"]),  # rclpy's range: value and bounds
    ("model:=4d", ["model", "'4d'", "'', 1d, 2d, 3d"]),                  # the choices (the on-set callback)
    ("reply_timeout:=abc", ["reply_timeout", "abc"]),                    # rclpy's static type
    ("max_lead_steps:=300.5", ["max_lead_steps", "300.5"]),              # not an integer
])
def test_range_type_and_choice_errors_name_the_parameter(args_node, rule: str, needles: list[str]) -> None:
    with pytest.raises(ConfigError) as e:
        args_node("plant", ["-p", rule])
    msg = str(e.value)
    assert msg.startswith("plant: ") and "\n" not in msg, msg
    for n in needles:
        assert n in msg, msg


def test_a_writable_parameter_is_set_through_rclpy_with_its_checks(ctx) -> None:
    """declare() can declare a live parameter (read_only False): rclpy's range, the table's choices and the
    parameter's own check refuse a bad value with one reason, at declaration and at a later set; a good
    value is applied; a read-only parameter stays refused."""
    table = (RosParam("gain", 1.0, "a gain", "", (0.0, 10.0), read_only=False,
                      check=lambda v: "gain: 5.0 is refused" if v == 5.0 else None),
             RosParam("mode", "a", "a mode", choices=("a", "b"), read_only=False),
             RosParam("fixed", 2, "a read-only number"))
    node = Node("live", context=ctx.context)
    ctx.nodes.append(node)
    assert declare(node, table) == {"gain": 1.0, "mode": "a", "fixed": 2}
    assert not node.describe_parameter("gain").read_only and node.describe_parameter("fixed").read_only

    def put(name: str, value: object) -> object:
        return node.set_parameters([Parameter(name, value=value)])[0]

    assert put("gain", 2.5).successful and node.get_parameter("gain").value == 2.5
    for name, value, needle in (("gain", 20.0, "gain"), ("gain", 5.0, "gain: 5.0 is refused"),
                                ("mode", "c", "'c' is not one of a, b"), ("fixed", 3, "read-only")):
        r = put(name, value)
        assert not r.successful and needle in r.reason, (name, value, r.reason)
    assert put("mode", "b").successful
    assert (node.get_parameter("gain").value, node.get_parameter("mode").value,
            node.get_parameter("fixed").value) == (2.5, "b", 2)
    bad = Node("live", context=ctx.context, parameter_overrides=[Parameter("gain", value=5.0)])
    ctx.nodes.append(bad)
    with pytest.raises(ConfigError, match=r"^live: .*gain: 5\.0 is refused"):  # the check at declaration
        declare(bad, table)


def test_the_empty_choice_is_shown() -> None:
    p = {q.name: q for q in TABLE["plant"]}
    assert p["model"].descriptor().additional_constraints == "one of: '', 1d, 2d, 3d"
    assert "one of ''|1d|2d|3d" in usage("plant")
    assert validate(p["seat"], "x") == "seat: 'x' is not one of '', " + ", ".join(SEATS)
    assert ", , " not in usage("plant") and ": , " not in p["seat"].descriptor().additional_constraints


@pytest.mark.parametrize("remap", ["/seat/suspension:=/run/status", "seat/suspension:=run/status"])
def test_own_topics_of_different_types_on_one_name(args_node, remap: str) -> None:
    with pytest.raises(ConfigError) as e:
        args_node("controller", ["-r", remap])
    msg = str(e.value)
    for n in ("topics.suspension", "topics.status", "/run/status", "sensor_msgs/msg/JointState",
              "diagnostic_msgs/msg/DiagnosticArray"):
        assert n in msg, msg


def test_namespace_moves_the_topics_without_conflict(args_node) -> None:
    v = args_node("plant", ["-r", "__ns:=/m1", "-p", "topics.seat_imu:=seat/imu"])
    assert v["topics.seat_imu"] == "seat/imu"
    with pytest.raises(ConfigError, match=r"topic type mismatch: topics.status \(diagnostic_msgs/msg/"
                                          r"DiagnosticArray\) and topics.seat_imu \(sensor_msgs/msg/Imu\) "
                                          r"both resolve to /m1/run/status"):
        args_node("plant", ["-r", "__ns:=/m1", "-p", "topics.seat_imu:=run/status"])


# ----------------------------------------------------------------------------- the argument parser
def test_split_follows_rcl() -> None:
    rest, ros = split_ros_args(["plant", "x", "--ros-args", "-p", "a:=1", "--", "y", "--ros-args", "-r"])
    assert rest == ["plant", "x", "y"]
    assert ros == [("-p", "a:=1"), ("-r", None)]


@pytest.mark.parametrize("pattern,fqn,hit", [
    ("/**", "/plant", True), ("/**", "/m1/a/plant", True), ("/*", "/plant", True), ("/*", "/m1/plant", False),
    ("plant", "/plant", True), ("plant", "/m1/plant", False), ("/m1/plant", "/m1/plant", True),
    ("/**/plant", "/m1/plant", True), ("/**/plant", "/plant", True), ("/m1/*", "/m1/plant", True),
    ("/m1/*", "/plant", False), ("controller", "/plant", False),
])
def test_section_patterns_match_as_rclpy(pattern: str, fqn: str, hit: bool) -> None:
    assert pattern_matches(pattern, fqn) is hit


@pytest.mark.parametrize("args", [
    ["-p", "a:="], ["-p", "1a:=2"], ["-r", "a:=b:=c"], ["-r", "__node:=a/b"], ["--log-level", "loud"],
    ["-p", "a:=[1, x]"], ["-e"],
])
def test_more_malformed_arguments(args: list[str]) -> None:
    """rcl refuses each; the one line names the argument as given."""
    with pytest.raises(ConfigError) as e:
        parse_ros_args(["plant", "--ros-args", *args], "plant")
    msg = str(e.value)
    assert "\n" not in msg and re.search(rf"(^|\W){re.escape(' '.join(args))}(\W|$)", msg), msg


@pytest.mark.parametrize("args", [
    ["-p", "a:=1"], ["-p", "n:a.b:=[x, z]"], ["-p", "a:=\"''\""], ["-r", "__ns:=/m1"], ["-r", "__node:=p2"],
    ["-r", "rostopic://a:=b"], ["-r", "n:~/a:=/b/c"], ["--log-level", "debug"], ["--log-level", "rcl:=WARN"],
    ["--disable-rosout-logs"], ["--params-file", "FILE"],
])
def test_valid_arguments_pass(tmp_path: Path, args: list[str]) -> None:
    f = _yaml(tmp_path, "/**:\n  ros__parameters: {}\n")
    parse_ros_args(["plant", "--ros-args", *[f if a == "FILE" else a for a in args]], "plant")


@pytest.mark.parametrize("law", ["controller.law=skyhook", "controller.error_signal=seat_velocity",
                                 "controller.error_signal=seat_acceleration"])
def test_estimated_deflection_cannot_drive_a_seat_velocity_law(law: str) -> None:
    """The IMU estimate gives e and e' only: a law on the seat's absolute velocity is refused, one line."""
    r = _run(["controller", "--ros-args", "-p", f"overrides:=[run.seat=sac+nss,{law}]",
              "-p", "deflection_source:=estimate"], timeout=30.0)
    assert r.returncode == 2, r.stderr
    line = _one_line(r)
    assert line.startswith("controller: error: ") and "cannot drive" in line and law.split("=")[1] in line

"""The ROS parameter table: config/graph.yaml uses only declared names with valid values; misspelt or
out-of-range parameters are refused with a one-line error naming them; --help lists the table."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import rclpy
import yaml

from compactor_ros.errors import ConfigError
from compactor_ros.nodes import init_ros
from compactor_ros.nodes._params import TABLE, timing, usage, use_ros_args, validate
from compactor_ros.nodes.plant_node import PlantNode
from compactor_ros.nodes.recorder_node import RecorderNode

GRAPH = Path(__file__).resolve().parents[2] / "config" / "graph.yaml"


def _flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_graph_yaml_names_and_values_are_in_the_table() -> None:
    doc = yaml.safe_load(GRAPH.read_text())
    auto = {"use_sim_time"}
    for node, section in doc.items():
        values = _flat(section["ros__parameters"])
        # '/**/plant' is the plant in any namespace (config/graph.yaml)
        targets = list(TABLE) if node == "/**" else [node.removeprefix("/**/")]
        for name, value in values.items():
            if name in auto:
                continue
            hits = [p for n in targets for p in TABLE[n] if p.name == name]
            assert hits, f"{node}: {name} is not a declared parameter"
            for p in hits:
                assert validate(p, value) is None, (node, name, value)


def test_graph_yaml_repeats_no_default() -> None:
    """One source of every default: the table (what --help shows); graph.yaml only sets what differs."""
    doc = yaml.safe_load(GRAPH.read_text())
    for node, section in doc.items():
        # '/**/plant' is the plant in any namespace (config/graph.yaml)
        targets = list(TABLE) if node == "/**" else [node.removeprefix("/**/")]
        for name, value in _flat(section["ros__parameters"]).items():
            for p in (q for n in targets for q in TABLE[n] if q.name == name):
                assert value != p.default, f"{node}: {name} = {value!r} repeats the default of --help"


def test_help_shows_the_defaults_that_apply() -> None:
    text = usage("plant")
    for p in TABLE["plant"]:
        assert f"  {p.name} = " in text
    assert "start_timeout = 30.0" in text and "ack_timeout = 10.0" in text
    from compactor_ros.config import load_config

    cfg = load_config()  # the scenario parameters' '' / -1 defaults mean the configuration's values
    assert f"packaged config: {cfg.run.model})" in text and f"packaged config: {cfg.run.duration_s})" in text


def test_validate_ranges_types_choices() -> None:
    p = {q.name: q for q in TABLE["plant"]}
    assert validate(p["reply_timeout"], 0.5) is None
    assert "outside" in validate(p["reply_timeout"], 0.0)
    assert "expected float" in validate(p["reply_timeout"], "fast")
    assert "not one of" in validate(p["fallback"], "brake")
    assert validate(p["max_lead_steps"], 400) is None and "outside" in validate(p["max_lead_steps"], 5000)
    assert "--ros-args" in usage("plant") and "reply_timeout" in usage("plant")


def test_the_table_file_is_typed_and_complete() -> None:
    """config/nodes.yaml: every range has the default's type (an integer parameter integer bounds), every
    recorded bag topic is a recorder parameter, the scenario choices are the catalogue's; a malformed entry
    is refused naming the file and the entry."""
    from compactor_ros.bag.schema import TOPICS
    from compactor_ros.catalogue import MODELS, SEATS
    from compactor_ros.nodes._params import _entry

    for node, params in TABLE.items():
        assert len({p.name for p in params}) == len(params), node
        for p in params:
            assert p.description, (node, p.name)
            if p.range is not None:
                assert all(type(b) is type(p.default) for b in p.range), (node, p.name, p.range)
                assert p.range[0] <= p.default <= p.range[1], (node, p.name)
    names = {p.name for p in TABLE["recorder"]}
    assert {f"topics.{k}" for k in TOPICS} <= names
    plant = {p.name: p for p in TABLE["plant"]}
    assert plant["model"].choices == ("", *MODELS) and plant["seat"].choices == ("", *SEATS)
    with pytest.raises(ConfigError, match=r"nodes.yaml: gain: .*not colour"):
        _entry("gain", {"default": 1.0, "doc": "a gain", "colour": "red"}, "nodes.yaml")
    with pytest.raises(ConfigError, match="gain: needs default and doc"):
        _entry("gain", {"default": 1.0}, "nodes.yaml")


@pytest.fixture
def command_line() -> Iterator[Callable[..., Any]]:
    """A private context initialised with a node's command line as spin_main does (init_ros, recorded)."""
    made: list[Any] = []

    def start(node: str, *args: str) -> Any:
        c = rclpy.context.Context()
        use_ros_args(init_ros([node, "--ros-args", *args], node, context=c), c)
        made.append(c)
        return c

    try:
        yield start
    finally:
        use_ros_args(None)
        for c in made:
            rclpy.try_shutdown(context=c)


def test_misspelt_parameter_is_refused(command_line, tmp_path: Path) -> None:
    c = command_line("recorder", "-p", f"bag_path:={tmp_path / 'b'}", "-p", "chunk_sise:=4096")
    with pytest.raises(ConfigError, match=r"^recorder: -p 'chunk_sise:=4096': unknown parameter 'chunk_sise' "
                                          r"\(did you mean 'chunk_size'\?\)$"):
        RecorderNode(context=c)


@pytest.mark.parametrize("where", ["-p", "wildcard"])
def test_removed_fast_cdr_is_refused_with_its_reason(command_line, tmp_path: Path, where: str) -> None:
    """fast_cdr no longer exists (the step topics are always raw CDR): a params file or -p that still sets it
    is refused naming the removal, in a node's own section and in the graph's wildcard section alike."""
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"fast_cdr": False}}}))
    c = command_line("plant", *(["-p", "fast_cdr:=false"] if where == "-p" else ["--params-file", str(f)]))
    with pytest.raises(ConfigError, match=r"parameter 'fast_cdr' was removed: .*always raw CDR"):
        PlantNode(context=c)


def test_params_file_is_loaded(ctx, tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump({"recorder": {"ros__parameters": {
        "bag_path": str(tmp_path / "bag"), "chunk_size": 65536, "overrides": ["run.duration_s=2.0"]}}}))
    node = RecorderNode(context=ctx.context, cli_args=["--ros-args", "--params-file", str(f)])
    try:
        assert node.get_parameter("chunk_size").value == 65536
        node.autostart()  # the configuration is read at configure (a managed node)
        assert timing(node.cfg).n_record == 2000
    finally:
        node.finish()
        node.destroy_node()

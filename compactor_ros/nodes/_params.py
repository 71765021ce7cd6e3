"""The ROS-level node parameters (rates, QoS depth, timeouts, topic names, config path): the table is data,
config/nodes.yaml (its header gives the format); this module declares it.

Model, controller and evaluation numbers are *not* here: every node receives ``config_path`` (+ ``overrides``)
and calls :func:`compactor_ros.config.load_config` (single source of truth, docs/parameters.md).
:func:`declare` gives each entry to rclpy with a typed default and a ``ParameterDescriptor`` (description,
unit, range, read-only): rclpy checks types and ranges, an on-set callback the choices (and a parameter's own
``check``), at declaration and, for a writable parameter, at every later set. rclpy's refusal is one
``ConfigError`` line. Where a key came from is the command line's (``_rosargs``: rcl parses it): one params
file serves the whole graph, a wildcard section (``/**:``) may hold any node's parameters (:data:`OWNERS`),
a key set for one node by name (``-p``, a ``plant:`` section) must be that node's.

The controller's live parameters (:data:`LIVE`, docs/graph.md "Live parameters") are the exception to "model
and controller numbers are not ROS parameters": its gains, limits and fault thresholds, named as their
configuration keys, are declared in its configure with the run's values (:func:`live_param`: unit and range
from the key's record) and are settable at run time; at start they come from the configuration only.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.node import Node

from compactor_ros.bag.schema import TOPICS
from compactor_ros.catalogue import MODELS, SEATS
from compactor_ros.config import Config, default_config_path, load_config, yaml_load
from compactor_ros.errors import ConfigError, did_you_mean
from compactor_ros.exchange import ExchangeGrid as Timing
from compactor_ros.exchange import exchange_grid as timing  # integer-ns timing, as the plant counts
from compactor_ros.nodes._rosargs import origins, parse_ros_args, use_ros_args, wants_help
from compactor_ros.nodes._typecheck import check_topic_types

__all__ = ["LIVE", "OWNERS", "REMOVED", "TABLE", "RosParam", "Timing", "check_topic_types", "declare",
           "live_param", "load_node_config", "parse_ros_args", "timing", "usage", "use_ros_args", "validate",
           "wants_help"]


@dataclass(frozen=True)
class RosParam:
    """One ROS parameter: name, typed default, description, optional range/choices, mutability, and
    ``check(value)``: the reason a value is refused (or None) beyond type, range and choices, run wherever
    rclpy sets the parameter."""

    name: str
    default: Any
    description: str
    unit: str = ""
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = True
    check: Callable[[Any], str | None] | None = None

    def descriptor(self) -> ParameterDescriptor:
        unit = f" [{self.unit}]" if self.unit else ""
        d = ParameterDescriptor(name=self.name, description=self.description + unit, read_only=self.read_only)
        if self.choices:
            d.additional_constraints = "one of: " + choices_text(self.choices)
        lo, hi = self.range or (0, 0)
        if self.range is None or isinstance(self.default, bool):
            pass
        elif isinstance(self.default, int):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        elif isinstance(self.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        return d


def _entry(name: str, spec: dict[str, Any], where: str) -> RosParam:
    """One entry of config/nodes.yaml as a RosParam (the file's header says the format)."""
    if "topic" in spec:  # default name and message type from the bag schema
        t = TOPICS[name.removeprefix("topics.")]
        return RosParam(name, t.name, f"{t.msgtype} topic ({spec['topic']}); remapping works too")
    unknown = set(spec) - {"default", "doc", "unit", "range", "choices", "writable"}
    if unknown or "default" not in spec or "doc" not in spec:
        raise ConfigError(f"{where}: {name}: needs default and doc, may have unit, range, choices, writable"
                          + (f" (not {', '.join(sorted(unknown))})" if unknown else ""))
    expand = {"@MODELS": MODELS, "@SEATS": SEATS}
    choices = spec.get("choices")
    return RosParam(name, list(TOPICS) if spec["default"] == "@TOPICS" else spec["default"], spec["doc"],
                    spec.get("unit", ""), tuple(spec["range"]) if "range" in spec else None,
                    None if choices is None else tuple(c for x in choices for c in expand.get(x, (x,))),
                    read_only=not spec.get("writable", False))


def _node_table(items: dict[str, Any], groups: dict[str, Any], where: str) -> tuple[RosParam, ...]:
    out: list[RosParam] = []
    for name, spec in items.items():
        if name.startswith("+"):
            out.extend(_node_table(groups[name[1:]], groups, where))
        elif name == "topics.*":
            out.extend(_entry(f"topics.{k}", spec, where) for k in TOPICS if k not in spec.get("except", ()))
        else:
            out.append(_entry(name, spec, where))
    return tuple(out)


_FILE = default_config_path().with_name("nodes.yaml")
_DATA = yaml_load(_FILE.read_text(encoding="utf-8"))

#: The controller's live parameters (docs/graph.md, "Live parameters"): (configuration key = ROS parameter
#: name, what it is). Declared in the controller's configure with the run's value, the unit and range of the
#: key's record (:func:`live_param`), writable; a change applies from the next sample the controller answers
#: and is recorded on topics.parameter_changes. The laws that read each: compactor_ros.control.LIVE_KEYS.
LIVE: tuple[tuple[str, str], ...] = tuple(_DATA["live"].items())


def live_param(name: str, description: str, cfg: Config, read_only: bool = False) -> RosParam:
    """The ROS parameter of configuration key ``name``: the run's value, the record's unit and range
    (``limits``, else ``range``, else [0, inf] for ``positive``/``nonnegative``; the record's own check
    runs at every set, :func:`compactor_ros.control.retune`)."""
    rec = cfg.param(name)
    bounds = rec.limits if rec.limits is not None else rec.range
    if bounds is None and rec.check in ("positive", "nonnegative") and isinstance(rec.default, float):
        bounds = (0.0, float("inf"))
    value = cfg.get(name)
    return RosParam(name, value, description + (f"; the run's configuration: {rec.why}" if rec.why else ""),
                    rec.unit, tuple(bounds) if bounds is not None else None, read_only=read_only)


#: Parameters by node name (config/nodes.yaml).
TABLE: dict[str, tuple[RosParam, ...]] = {n: _node_table(items, _DATA["groups"], str(_FILE))
                                          for n, items in _DATA["nodes"].items()}


#: Which nodes of the graph declare each parameter: a wildcard params-file section (``/**:``) given to every
#: node may hold any of these. The player declares no parameters of its own (its options are command-line
#: flags, bag/playback.py), only rclpy's built-ins (``use_sim_time``, ...) that every node has.
OWNERS: dict[str, tuple[str, ...]] = {}
for _node, _ps in TABLE.items():
    for _p in _ps:
        OWNERS[_p.name] = (*OWNERS.get(_p.name, ()), _node)
for _name, _ in LIVE:
    OWNERS[_name] = ("controller",)
del _node, _ps, _p, _name

#: Parameters that no longer exist, with what to do instead: a params file or ``-p`` that still sets one is
#: refused with this line (not a silent change of behaviour, not the generic "unknown parameter").
REMOVED: dict[str, str] = dict(_DATA["removed"])

#: What ``--help`` says about exit codes (docs/graph.md, "Shutdown").
EXIT_CODES: dict[str, str] = dict(_DATA["exit_codes"])

def choices_text(choices: Iterable[str], sep: str = ", ") -> str:
    """``choices`` for a message, the empty choice shown as ``''`` (``'', 1d, 2d, 3d``)."""
    return sep.join(c if c else "''" for c in choices)


def _reason(p: RosParam, value: Any) -> str | None:
    """What rclpy cannot check itself: the choices and the parameter's own ``check``."""
    if p.choices is not None and isinstance(value, str) and value not in p.choices:
        return f"{p.name}: {value!r} is not one of {choices_text(p.choices)}"
    return p.check(value) if p.check is not None else None


def validate(p: RosParam, value: Any) -> str | None:
    """The reason ``value`` is not acceptable for ``p`` (type, range, choices, check), or None, without a
    node: what rclpy and :func:`declare` would refuse (config/graph.yaml's test, tools)."""
    d = p.default
    if isinstance(d, list):
        ok = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and (
            isinstance(d, float) or isinstance(value, int) or float(value).is_integer())
    else:
        ok = type(value) is type(d)
    if not ok:
        return f"{p.name}: expected {'a list of strings' if isinstance(d, list) else type(d).__name__}, " \
               f"got {value!r}"
    if p.range is not None and not isinstance(d, bool) and not p.range[0] <= value <= p.range[1]:
        unit = f" {p.unit}" if p.unit else ""
        return f"{p.name}: {value!r}{unit} is outside the allowed range [{p.range[0]}, {p.range[1]}]"
    return _reason(p, value)


def _clean(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [v for v in value if v != ""]  # [""] is how an empty string array is declared
    return value


def _check_keys(node: Node, kind: str, by_name: dict[str, RosParam]) -> None:
    """Refuse the command line's keys for this node that it does not declare (rclpy would drop them).

    A key set for this node by name (``-p``, a params-file section naming it) must be one of its parameters;
    a key of a wildcard section (``/**:``) may be any graph node's (:data:`OWNERS`), the others ignore it.
    """
    me = node.get_name()
    for key, (explicit, origin) in sorted(origins(node).items()):
        if key in by_name or node.has_parameter(key):
            continue
        if kind == "controller" and key.startswith(("controller.", "sensing.")):
            # the live parameters start from the run's configuration (one source of the run's numbers)
            raise ConfigError(f"{me}: {origin}: {key} is a configuration key: the controller takes its start "
                              f"value from the run's configuration (-p \"overrides:=['{key}=...']\", or "
                              f"compactor --set {key}=...); a live one is set while the node runs (ros2 "
                              "param set, SetParameters; docs/graph.md, 'Live parameters')")
        if key in REMOVED:
            raise ConfigError(f"{me}: {origin}: parameter '{key}' was removed: {REMOVED[key]}")
        owners = OWNERS.get(key)
        if owners and explicit:
            raise ConfigError(f"{me}: {origin}: {key} is a parameter of {' and '.join(owners)}, "
                              f"not of {kind}")
        if not owners:
            hint = did_you_mean(key, by_name if explicit else OWNERS) or f" (see `{kind} --help`)"
            raise ConfigError(f"{me}: {origin}: unknown parameter '{key}'{hint}")


def _declare_one(node: Node, p: RosParam) -> Any:
    """``node.declare_parameter`` of ``p``; an integer literal for a double (``-p duration_s:=5``, or an
    integral double for an integer) is converted, which rclpy's static types refuse."""
    try:
        return node.declare_parameter(p.name, p.default, p.descriptor()).value
    except InvalidParameterTypeException:
        if isinstance(p.default, bool) or not isinstance(p.default, (int, float)):
            raise
        # read the override through a dynamically typed declaration, then declare it typed
        raw = node.declare_parameter(p.name, p.default, ParameterDescriptor(dynamic_typing=True)).value
        node.undeclare_parameter(p.name)
        kind = type(p.default)
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or kind(raw) != raw:
            raise
        return node.declare_parameter(p.name, kind(raw), p.descriptor(), ignore_override=True).value


def declare(node: Node, table: Sequence[RosParam] | str) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node``; return their values.

    The command line's keys for this node are checked first (:func:`_check_keys`); then rclpy declares each
    parameter (types, ranges, read-only from the descriptor; choices and ``check`` by an on-set callback
    registered first, so rclpy runs it at each declaration and at every later set); then
    :func:`check_topic_types`. Every refusal is a ConfigError, one line ``<node>: <rclpy's reason>``.
    """
    params = TABLE[table] if isinstance(table, str) else tuple(table)
    kind = table if isinstance(table, str) else node.get_name()
    by_name = {p.name: p for p in params}
    _check_keys(node, kind, by_name)

    def on_set(changes: Iterable[Any]) -> SetParametersResult:
        for c in changes:
            reason = _reason(by_name[c.name], c.value) if c.name in by_name else None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    try:
        out = {p.name: _clean(_declare_one(node, p)) for p in params}
    except (ParameterException, TypeError, ValueError) as exc:
        raise ConfigError(f"{node.get_name()}: {' '.join(str(exc).split())}") from None
    check_topic_types(node, out)
    return out


def load_node_config(values: dict[str, Any]) -> Config:
    """The product Config named by the ``config_path`` and ``overrides`` parameters (one loader)."""
    from compactor_ros.nodes._scenario import scenario_overrides

    path = values.get("config_path") or None
    # the plant's scenario parameters (model, seat, ...) apply last, over config_path and overrides
    overrides = list(values.get("overrides") or []) + scenario_overrides(values)
    return load_config(path, overrides)


def usage(node: str) -> str:
    """``--help`` text of a node executable: its ROS parameters with defaults, units and ranges."""
    from compactor_ros.nodes._scenario import UNSET

    lines = [f"usage: {node} [--ros-args -p NAME:=VALUE ... -r FROM:=TO ... --params-file FILE]", "",
             f"ROS 2 node '{node}' of compactor_ros. Parameters:"]
    for p in TABLE[node]:
        extra = [p.unit] if p.unit else []
        if p.range is not None:
            extra.append(f"range [{p.range[0]}, {p.range[1]}]")
        if p.choices:
            extra.append("one of " + choices_text(p.choices, "|"))
        if not p.read_only:
            extra.append("settable at run time")
        if p.name in UNSET:  # '' / -1: the configuration's value
            extra.append(f"packaged config: {_packaged(p.name)}")
        tail = f" ({'; '.join(extra)})" if extra else ""
        lines.append(f"  {p.name} = {_clean(p.default)!r}{tail}\n      {p.description}")
    if node == "controller":
        lines.append("Live parameters, declared in configure with the run's configuration values (unit and "
                     "range from config/compactor.yaml; the packaged values shown), settable at run time "
                     "(ros2 param set, SetParameters; docs/graph.md, 'Live parameters'):")
        try:
            cfg: Config | None = load_node_config({})
        except ConfigError:
            cfg = None
        for name, what in LIVE:
            p = live_param(name, what, cfg) if cfg is not None else None
            head = f" = {p.default!r}" + (f" ({p.unit})" if p.unit else "") if p is not None else ""
            lines.append(f"  {name}{head}\n      {what}")
    lines.append("Exit codes: " + EXIT_CODES[node])
    lines.append("Model numbers come only from config_path (+ overrides): see config/compactor.yaml; "
                 "docs/graph.md describes the graph.")
    return "\n".join(lines)


def _packaged(name: str) -> Any:
    from compactor_ros.nodes._scenario import SCENARIO_KEYS

    try:
        return load_node_config({}).get(SCENARIO_KEYS[name])
    except ConfigError:
        return "?"

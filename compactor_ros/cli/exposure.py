"""``compactor exposure``: the daily A(8) and VDV of several tasks (EU 2002/44/EC, HSE calculator method).

Example::

    compactor exposure --task compaction 5h bags/run1 --task travel 1.5h logger.csv \\
        --task idle 1h aw=0.05,0.04,0.12

Each ``--task NAME DURATION SOURCE [KEY=VALUE ...]`` is one activity of the day: its daily duration
(``5``, ``5h``, ``90min``, ``300s``) and where its vibration comes from, a bag or CSV (evaluated by the
analyze library: per-axis a_w and VDV where the record has them) or the values themselves:
``aw=Z`` or ``aw=X,Y,Z`` [m/s²] (frequency weighted, without k factors), ``vdv=Z`` or ``vdv=X,Y,Z``
[m s^-1.75] with ``measured=DURATION`` (the time the VDV was measured over). Further ``KEY=VALUE`` items of
a file task go to the reader (``topic=/m1/seat/imu``, ``seat_column=az``, ``gravity=removed``, ...).
The numerics are :mod:`compactor_ros.comfort.exposure` (docs/exposure.md). Module level imports no numerics.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path
from typing import Any

from compactor_ros.cli._args import add_config_args, load_cli_config
from compactor_ros.errors import ConfigError

__all__ = ["add_parser", "main", "parse_duration_h", "parse_task", "task_from_record"]

#: KEY=VALUE items of a file task passed on to the bag / CSV reader.
READER_KEYS = ("topic", "floor_topic", "time_column", "seat_column", "floor_column", "gravity", "skip")
_UNITS_H = {"h": 1.0, "hr": 1.0, "min": 1.0 / 60.0, "m": 1.0 / 60.0, "s": 1.0 / 3600.0}


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``compactor exposure``."""
    p = subparsers.add_parser(
        "exposure", help="daily A(8) and VDV of several tasks (EU 2002/44/EC action/limit values)",
        description="Combine the tasks of a working day into the daily exposure of EU 2002/44/EC Annex B, "
                    "as the HSE whole-body vibration calculator does: per axis A(8) = k sqrt(sum a_w^2 T "
                    "/ 8 h) and the total VDV (each task's VDV scaled to its daily duration by the "
                    "fourth-power rule), k = 1.4, 1.4, 1.0 (ISO 2631-1 health); the dominant axis against "
                    "the action and limit values (A(8) 0.5 / 1.15 m/s², VDV 9.1 / 21 m s^-1.75) and the "
                    "time to reach each. docs/exposure.md.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
               "  compactor exposure --task compaction 5h bags/run1 --task travel 90min logger.csv\n"
               "  compactor exposure --task compaction 6h aw=0.21,0.18,0.62 vdv=3.1,2.8,9.4 measured=20min\n"
               "  compactor exposure --tasks day.yaml --json")
    p.add_argument("--task", dest="tasks", action="append", nargs="+", default=[],
                   metavar="ITEM",
                   help="NAME DURATION SOURCE [KEY=VALUE ...] (repeatable): DURATION 5, 5h, 90min, 300s; "
                        "SOURCE a bag or CSV file, or aw=Z / aw=X,Y,Z [m/s^2] with optional vdv=Z / "
                        "vdv=X,Y,Z [m/s^1.75] and measured=DURATION; file tasks take reader options "
                        "topic=, seat_column=, time_column=, gravity=, skip=")
    p.add_argument("--tasks", dest="task_file", metavar="FILE",
                   help="YAML list of tasks: {name, hours, file | a_w: {x, y, z} | a_w_z, vdv: {...}, "
                        "measured_s, topic, ...}")
    add_config_args(p, set_example="comfort.eu_action=0.5")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--strict", action="store_true",
                   help="exit 5 when any finding was raised on an input (docs/validity.md)")
    p.set_defaults(func=main)
    return p


def parse_duration_h(text: str, what: str) -> float:
    """``5`` / ``5h`` / ``90min`` / ``300s`` → hours (a bare number is hours). ConfigError naming ``what``."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*([a-zA-Z]*)\s*", str(text))
    if not m or (m.group(2) and m.group(2).lower() not in _UNITS_H):
        raise ConfigError(f"{what}: {text!r} is not a duration (5, 5h, 90min, 300s)")
    v = float(m.group(1)) * _UNITS_H[m.group(2).lower() or "h"]
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"{what}: {text!r} must be > 0")
    return v


def _axes_values(text: str, what: str) -> dict[str, float]:
    parts = [s.strip() for s in str(text).split(",")]
    try:
        vals = [float(s) for s in parts]
    except ValueError:
        raise ConfigError(f"{what}: {text!r} is not a number or three numbers x,y,z") from None
    if len(vals) == 1:
        return {"z": vals[0]}
    if len(vals) == 3:
        return dict(zip(("x", "y", "z"), vals, strict=True))
    raise ConfigError(f"{what}: give one value (z) or three (x,y,z), got {len(vals)}")


def parse_task(items: list[str]) -> dict[str, Any]:
    """One ``--task`` item list → a task spec dict (name, hours, file or a_w/vdv/measured_s, reader)."""
    if len(items) < 3:
        raise ConfigError(f"--task {' '.join(items)}: needs NAME DURATION SOURCE")
    name, dur, *rest = items
    spec: dict[str, Any] = {"name": name, "hours": parse_duration_h(dur, f"--task {name}: duration"),
                            "reader": {}}
    what = f"--task {name}"
    for it in rest:
        key, eq, val = it.partition("=")
        key = key.strip().lower().replace("-", "_")
        if not eq:
            if "file" in spec:
                raise ConfigError(f"{what}: two sources ({spec['file']!r} and {it!r})")
            spec["file"] = it
        elif key in ("aw", "a_w"):
            spec["a_w"] = _axes_values(val, f"{what}: aw")
        elif key == "vdv":
            spec["vdv"] = _axes_values(val, f"{what}: vdv")
        elif key in ("measured", "measured_s"):
            spec["measured_s"] = parse_duration_h(val, f"{what}: measured") * 3600.0
        elif key in READER_KEYS:
            spec["reader"][key] = float(val) if key == "skip" else val
        else:
            raise ConfigError(f"{what}: unknown item {it!r} (aw=, vdv=, measured=, "
                              + ", ".join(f"{k}=" for k in READER_KEYS) + ")")
    return spec


def _specs_from_yaml(path: str) -> list[dict[str, Any]]:
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"--tasks {path}: file not found") from None
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"--tasks {path}: cannot read ({str(exc).splitlines()[0]})") from None
    if isinstance(data, dict):
        data = data.get("tasks")
    if not isinstance(data, list):
        raise ConfigError(f"--tasks {path}: expected a list of tasks (or a mapping with 'tasks')")
    out = []
    for i, t in enumerate(data):
        if not isinstance(t, dict) or "name" not in t or "hours" not in t:
            raise ConfigError(f"--tasks {path}: task {i + 1} needs 'name' and 'hours'")
        name = str(t["name"])
        spec: dict[str, Any] = {"name": name, "reader": {},
                                "hours": parse_duration_h(str(t["hours"]), f"--tasks {path}: {name}: hours")}
        for key, val in t.items():
            if key in ("name", "hours"):
                continue
            if key == "file":
                spec["file"] = str(val)
            elif key in ("a_w", "vdv"):
                if isinstance(val, dict):
                    spec[key] = {str(a): float(v) for a, v in val.items()}
                else:
                    spec[key] = _axes_values(str(val), f"--tasks {path}: {name}: {key}")
            elif re.fullmatch(r"(a_w|vdv)_[xyz]", key):
                spec.setdefault(key[:-2], {})[key[-1]] = float(val)
            elif key == "measured_s":
                spec["measured_s"] = float(val)
            elif key in READER_KEYS:
                spec["reader"][key] = val
            else:
                raise ConfigError(f"--tasks {path}: {name}: unknown key {key!r}")
        out.append(spec)
    return out


def _analyze(path: str, cfg: Any, reader: dict[str, Any]) -> dict[str, Any]:
    """The analyze library's evaluation of one bag or CSV (the record of ``compactor analyze --json``)."""
    try:
        from compactor_ros.measure import analyze_file  # type: ignore[import-not-found]
    except ImportError:
        from compactor_ros.cli.analyze import analyze_file
    if not Path(path).exists():
        raise ConfigError(f"--task: {path}: no such file or directory")
    return analyze_file(path, cfg=cfg, **reader)


def task_from_record(name: str, hours: float, rec: dict[str, Any], source: str) -> Any:
    """A :class:`~compactor_ros.comfort.exposure.Task` from an analyze record: per-axis a_w and VDV where it
    has them (``axes`` {x, y, z: {a_w, vdv}}, or the flat ``a_wx``/``a_wy``/``a_w`` and ``vdv_x``/``vdv_y``/
    ``vdv``), measured over its ``duration_s``."""
    from compactor_ros.comfort.exposure import Task

    aw: dict[str, float] = {}
    vdv: dict[str, float] = {}
    axes = rec.get("axes")
    if isinstance(axes, dict):
        for a in ("x", "y", "z"):
            d = axes.get(a)
            if isinstance(d, dict):
                if d.get("a_w") is not None:
                    aw[a] = float(d["a_w"])
                if d.get("vdv") is not None:
                    vdv[a] = float(d["vdv"])
    flat = {"x": ("a_wx", "vdv_x"), "y": ("a_wy", "vdv_y"), "z": ("a_w", "vdv")}
    for a, (ka, kv) in flat.items():
        if a not in aw and rec.get(ka) is not None:
            aw[a] = float(rec[ka])
        if a not in vdv and rec.get(kv) is not None:
            vdv[a] = float(rec[kv])
    return Task(name=name, hours=hours, a_w=aw, vdv=vdv, measured_s=float(rec["duration_s"]) if vdv else None,
                source=source)


def _build(specs: list[dict[str, Any]], cfg: Any) -> tuple[list[Any], list[Any], dict[str, Any]]:
    """Tasks, the findings of their inputs, and each file task's record summary."""
    from dataclasses import replace

    from compactor_ros.comfort.exposure import Task, given_findings
    from compactor_ros.validity import findings_from

    tasks, found, records = [], [], {}
    for s in specs:
        has_values = "a_w" in s or "vdv" in s
        if "file" in s and has_values:
            raise ConfigError(f"--task {s['name']}: give a file or values (aw=, vdv=), not both")
        if "file" in s:
            if "measured_s" in s:
                raise ConfigError(f"--task {s['name']}: measured= is for given values; a file's duration "
                                  "is its own")
            rec = _analyze(s["file"], cfg, s["reader"])
            for f in findings_from(rec.get("warnings") or []):
                found.append(replace(f, source=f"{s['name']}: {f.source or s['file']}"))
            records[s["name"]] = {"file": s["file"], "duration_s": rec.get("duration_s"),
                                  "valid": rec.get("valid", True)}
            tasks.append(task_from_record(s["name"], s["hours"], rec, s["file"]))
        elif has_values:
            if s["reader"]:
                raise ConfigError(f"--task {s['name']}: {', '.join(s['reader'])} apply to a file source")
            tasks.append(Task(name=s["name"], hours=s["hours"], a_w=s.get("a_w", {}), vdv=s.get("vdv", {}),
                              measured_s=s.get("measured_s"), source="given"))
            found += given_findings(tasks[-1], float(cfg.comfort.running_tau_s))
        else:
            raise ConfigError(f"--task {s['name']}: no source (a bag or CSV, or aw=...)")
    return tasks, found, records


def _fmt(v: Any, spec: str = "6.3f") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return f"{'-':>{len(format(0.0, spec))}}"
    return format(v, spec)


def _hours(v: float | str | None) -> str:
    if isinstance(v, str):  # withheld: "not evaluated: CODES"
        return v
    if v is None:
        return "never (no vibration)"
    if v >= 24.0:
        return f"{v:.0f} h (> a day)"
    return f"{v:.2f} h" if v >= 1.0 else f"{60.0 * v:.0f} min"


def _human(d: dict[str, Any]) -> str:
    k = d["k_health"]
    lines = [f"compactor exposure: {len(d['tasks'])} task(s), {d['hours']:g} h a day "
             f"(EU 2002/44/EC Annex B; k = {k[0]:g}, {k[1]:g}, {k[2]:g}, ISO 2631-1 health)",
             "  task              hours   a_wx    a_wy    a_wz   | A_x(8)  A_y(8)  A_z(8) | VDV_x   VDV_y"
             "   VDV_z   source"]
    ax = d["axes"]

    def cell(v: float, axis: str, spec: str) -> str:
        return _fmt(v if ax[axis]["measured"] else None, spec)

    for t in d["tasks"]:
        aw, pa, pv = t["a_w"], t["partial_a8"], t["partial_vdv"]
        has = {a: a in aw or a in t["vdv"] for a in "xyz"}
        lines.append(f"  {t['name'][:16]:<16} {t['hours']:6.2f}  " + "  ".join(_fmt(aw.get(a)) for a in "xyz")
                     + "  | " + "  ".join(_fmt(pa[a] if has[a] else None) for a in "xyz")
                     + " | " + "  ".join(_fmt(pv[a] if has[a] else None, "6.2f") for a in "xyz")
                     + f"   {t['source']}")
    lines.append(f"  {'day':<16} {d['hours']:6.2f}  " + " " * 22 + "  | "
                 + "  ".join(cell(ax[a]["a8"], a, "6.3f") for a in "xyz")
                 + " | " + "  ".join(cell(ax[a]["vdv"], a, "6.2f") for a in "xyz"))
    ev = d["eu_values"]

    held = (d.get("verdicts_withheld") or {}).get("eu")

    def verdict(key: str) -> str:
        from compactor_ros.validity import not_evaluated

        v = d[key]
        if held or v is None:
            return not_evaluated(held or ["no value"])
        return "exceeded" if v else "not exceeded"

    lines += [
        f"  A(8) = {d['a8']:.3f} m/s^2 (axis {d['dominant_axis_a8']}): action value {ev['a8_action']:g} "
        f"{verdict('eu_action_exceeded')}, limit value {ev['a8_limit']:g} {verdict('eu_limit_exceeded')}",
        f"    time for this mix of tasks to reach the action value: {_hours(d['hours_to_a8_action'])}, the "
        f"limit value: {_hours(d['hours_to_a8_limit'])}",
        f"  VDV  = {d['vdv']:.2f} m/s^1.75 (axis {d['dominant_axis_vdv']}): action value "
        f"{ev['vdv_action']:g} {verdict('eu_vdv_action_exceeded')}, limit value {ev['vdv_limit']:g} "
        f"{verdict('eu_vdv_limit_exceeded')}",
        f"    time for this mix to reach the VDV action value: {_hours(d['hours_to_vdv_action'])}, the limit "
        f"value: {_hours(d['hours_to_vdv_limit'])}",
    ]
    for t in d["tasks"]:
        if isinstance(t["hours_to_a8_action"], str):  # withheld
            lines.append(f"  {t['name']} alone: times to the action and limit values "
                         f"{t['hours_to_a8_action']}")
            continue
        lines.append(f"  {t['name']} alone (axis {d['dominant_axis_a8']}): A(8) action value in "
                     f"{_hours(t['hours_to_a8_action'])}, limit value in {_hours(t['hours_to_a8_limit'])}; "
                     f"VDV action value in {_hours(t['hours_to_vdv_action'])}")
    for n in d["notes"]:
        lines.append(f"  note: {n}")
    from compactor_ros.validity import findings_lines

    if d.get("warnings"):
        lines += findings_lines(d["warnings"])
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """Entry of ``compactor exposure``; returns the exit code."""
    from compactor_ros.comfort.exposure import daily_exposure
    from compactor_ros.jsonutil import json_safe
    from compactor_ros.validity import VERDICT_FIELDS, exit_code, gate, not_evaluated

    specs = [parse_task(list(t)) for t in args.tasks]
    if args.task_file:
        specs += _specs_from_yaml(args.task_file)
    if not specs:
        raise ConfigError("no task: give --task NAME DURATION SOURCE (repeatable) or --tasks FILE")
    cfg = load_cli_config(args)
    tasks, found, records = _build(specs, cfg)
    day = daily_exposure(tasks, eav=float(cfg.comfort.eu_action), elv=float(cfg.comfort.eu_limit))
    d = day.to_dict()
    d["inputs"] = records
    gate(d, found)
    for row in d["tasks"] if d["verdicts_withheld"].get("eu") else ():  # each task's times: withheld too
        for key in VERDICT_FIELDS["eu"]:
            if key in row:
                row[key] = not_evaluated(d["verdicts_withheld"]["eu"])
    if args.json:
        print(json.dumps(json_safe(d), sort_keys=True, allow_nan=False))
    else:
        print(_human(d))
    return exit_code(found, args.strict)

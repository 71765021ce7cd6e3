"""Generate docs/parameters.md from config/compactor.yaml (the one source of every parameter).

Usage::

    python -m compactor_ros.paramdoc            # rewrite docs/parameters.md
    python -m compactor_ros.paramdoc --check    # exit 1 if docs/parameters.md is stale
    python -m compactor_ros.paramdoc --stdout   # print the page

The page lists every parameter record (value, unit, provenance tag, range / limits / choices, reason) in the
order of the YAML file, one table per top-level section. Only the standard library and the config loader
are imported, so the command is fast and needs no numerics.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from compactor_ros.config import Param, load_config
from compactor_ros.errors import CompactorError

__all__ = ["DEFAULT_OUTPUT", "DEFAULT_SCHEMA", "generate", "main", "render"]

_ROOT = Path(__file__).resolve().parent.parent
#: The schema/defaults file of a source checkout.
DEFAULT_SCHEMA = _ROOT / "config" / "compactor.yaml"
#: The generated page of a source checkout.
DEFAULT_OUTPUT = _ROOT / "docs" / "parameters.md"

_TAGS = (
    ("paper", "stated in Jiang et al. 2023 (tables, equations, text)"),
    ("derived", "arithmetic from paper numbers, reproducible"),
    ("estimate", "engineering estimate with a plausible range and a reason; the only values calibration "
                 "may move (inside their ranges)"),
    ("standard", "ISO standard, EU directive or textbook relation"),
    ("design", "product choice"),
    ("run", "run setting"),
)

_SECTION_TITLES = {
    "gravity": "Gravity",
    "run": "Run settings",
    "operation": "Operation",
    "excitation": "Drum excitation",
    "vehicle": "Vehicle: masses, inertias, mounts, isolators, tyres, geometry, articulation",
    "soil": "Soil: drum contact and wheel contact",
    "terrain": "Terrain (ISO 8608)",
    "seat": "Seat",
    "controller": "Controller and actuator",
    "rig": "Seat rig",
    "comfort": "Comfort evaluation (ISO 2631-1)",
    "sensing": "Real sensors: monitor, estimator, simulated sensor",
}


def _num(v: Any) -> str:
    """A number as short as possible without losing its value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        short = f"{v:.6g}"
        return short if float(short) == v else repr(v)
    return str(v)


def _value(v: Any) -> str:
    if isinstance(v, str):
        return f"`{v}`" if v else '`""`'
    if isinstance(v, list):
        return "`[" + ", ".join(_num(x) for x in v) + "]`"
    return _num(v)


def _cell(text: str) -> str:
    """Escape what would break a Markdown table cell or start emphasis."""
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*").replace("\n", " ").strip()


def _bounds(p: Param) -> str:
    parts = []
    if p.range is not None:
        parts.append(f"range [{_num(p.range[0])}, {_num(p.range[1])}]"
                     + (" (plausible)" if p.limits is not None else ""))
    if p.limits is not None:
        parts.append(f"limits [{_num(p.limits[0])}, {_num(p.limits[1])}]")
    if p.check == "positive":
        parts.append("> 0")
    elif p.check == "nonnegative":
        parts.append(">= 0")
    if p.choices is not None:
        parts.append("one of " + ", ".join(f"`{_num(c)}`" for c in p.choices))
    return "; ".join(parts)


def _sibling(name: str) -> str:
    """A link to the page ``docs/<name>.md`` from the generated page (which lives in docs/ too)."""
    return f"[{name}.md]({name}.md)"


def render(params: dict[str, Param], source: str = "config/compactor.yaml") -> str:
    """The Markdown page for the parameter records ``params`` (in their file order)."""
    out = [
        "# Parameters",
        "",
        f"Generated from `{source}` by `python -m compactor_ros.paramdoc`; do not edit by hand "
        "(`python -m compactor_ros.paramdoc --check` fails when this page is stale).",
        "",
        "Every number of the model, the controller and the evaluation is a record in that file: value, "
        "unit, provenance tag, bounds and reason. Override any of them with `--set key=value` or "
        "`--config my.yaml` (plain values); a value outside its bounds, a wrong type or an unknown key is "
        "rejected with one line naming the key. **range** is the plausible interval (used by sensitivity "
        "studies and calibration; "
        "enforced unless hard **limits** are given), **limits** are hard bounds. The equations these numbers "
        f"enter are in {_sibling('model')} and {_sibling('comfort')}.",
        "",
        "Provenance tags:",
        "",
    ]
    out += [f"- **{tag}**: {text}" for tag, text in _TAGS]
    out.append("")
    sections: dict[str, list[Param]] = {}
    for key, p in params.items():
        sections.setdefault(key.split(".", 1)[0], []).append(p)
    for sec, plist in sections.items():
        out += [f"## {_SECTION_TITLES.get(sec, sec)}", ""]
        out += ["| key | value | unit | tag | bounds | reason |", "|---|---|---|---|---|---|"]
        for p in plist:
            out.append(f"| `{p.key}` | {_value(p.default)} | {_cell(p.unit)} | {p.tag} | {_cell(_bounds(p))} "
                       f"| {_cell(p.why)} |")
        out.append("")
    return "\n".join(out)


def generate(schema: Path = DEFAULT_SCHEMA) -> str:
    """The page for the schema file ``schema`` (default: config/compactor.yaml of this checkout)."""
    cfg = load_config(schema_path=schema)
    try:
        source = schema.resolve().relative_to(_ROOT).as_posix()
    except ValueError:
        source = schema.name
    return render(cfg.params, source)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: write, check or print docs/parameters.md."""
    ap = argparse.ArgumentParser(prog="python -m compactor_ros.paramdoc",
                                 description="Generate docs/parameters.md from config/compactor.yaml.")
    ap.add_argument("--config", type=Path, default=DEFAULT_SCHEMA,
                    help=f"schema/defaults file (default: {DEFAULT_SCHEMA.relative_to(_ROOT)})")
    ap.add_argument("--output", type=Path, default=DEFAULT_OUTPUT,
                    help=f"page to write or check (default: {DEFAULT_OUTPUT.relative_to(_ROOT)})")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="exit 1 if the page differs from the generated one")
    mode.add_argument("--stdout", action="store_true", help="print the page instead of writing it")
    args = ap.parse_args(argv)
    try:
        text = generate(args.config)
    except CompactorError as exc:
        print(f"paramdoc: {exc}", file=sys.stderr)
        return 2
    if args.stdout:
        sys.stdout.write(text)
        return 0
    if args.check:
        try:
            current = args.output.read_text(encoding="utf-8")
        except OSError:
            current = None
        if current != text:
            print(f"paramdoc: {args.output} is stale; run: python -m compactor_ros.paramdoc", file=sys.stderr)
            return 1
        return 0
    args.output.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

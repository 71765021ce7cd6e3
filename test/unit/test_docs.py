"""The repository documents itself: no reference leaves it, every Markdown link resolves, the parameter page is
fresh and docs/model.md reaches the code of every element law in one hop.

Scans the tracked files (``git ls-files``), so a file nobody committed is not judged.
"""

from __future__ import annotations

import re
import subprocess
from functools import cache
from pathlib import Path

import pytest

from compactor_ros import paramdoc
from compactor_ros.config import load_config

ROOT = Path(__file__).resolve().parents[2]
SELF = Path(__file__).resolve().relative_to(ROOT).as_posix()

#: Names of the design notes this project grew from; a citation of one must name a file of this repository.
NOTE_NAMES = ("model", "ros2", "iso2631", "style")
_NOTE_REF = re.compile(r"(?<![\w/.-])((?:[\w.-]+/)*(?:" + "|".join(NOTE_NAMES) + r")\.md)\b")
_OUTSIDE = re.compile(r"\.\./shared|(?<!\.\./)\bshared/(?:spec|paper)\b")
_SECTION_NO = re.compile(r"\.md\s*§")
_ISSUE = re.compile(r"\b[Ii]ssues?\s+#?\d+")
_MD_LINK = re.compile(r"!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_MD_REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*(\S+)", re.M)
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
_CODE_SPAN = re.compile(r"`[^`\n]*`")


@cache
def tracked_files() -> tuple[str, ...]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=30)
    except (OSError, subprocess.CalledProcessError) as exc:  # pragma: no cover - needs a git checkout
        pytest.skip(f"not a git checkout ({exc})")
    return tuple(p for p in out.stdout.decode().split("\0") if p)


def _text(rel: str) -> str | None:
    path = ROOT / rel
    if not path.is_file():
        return None  # deleted in the work tree, not yet committed
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _resolves(rel: str, target: str) -> bool:
    here = (ROOT / rel).parent
    return (ROOT / target).exists() or (here / target).exists()


def reference_problems(rel: str, text: str) -> list[str]:
    """Every reference in ``text`` (of tracked file ``rel``) that leaves the repository or names an issue."""
    bad = []
    for no, line in enumerate(text.splitlines(), 1):
        where = f"{rel}:{no}"
        for m in _OUTSIDE.finditer(line):
            bad.append(f"{where}: path outside the repository {m.group(0)!r}")
        for m in _SECTION_NO.finditer(line):
            bad.append(f"{where}: design-note section number {line[max(0, m.start() - 12):m.end() + 3]!r}")
        for m in _NOTE_REF.finditer(line):
            if not _resolves(rel, m.group(1)):
                bad.append(f"{where}: {m.group(1)!r} is not a file of this repository (cite docs/...)")
        for m in _ISSUE.finditer(line):
            bad.append(f"{where}: issue-tracker reference {m.group(0)!r}")
    return bad


def link_problems(rel: str, text: str) -> list[str]:
    """Relative Markdown links of ``text`` (a tracked .md file) that do not resolve to an existing path."""
    prose = _FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    bad = []
    for no, line in enumerate(prose.splitlines(), 1):
        line = _CODE_SPAN.sub("", line)
        targets = [m.group(1) for m in _MD_LINK.finditer(line)] + [m.group(1) for m in _MD_REF_DEF.finditer(line)]
        for target in targets:
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("#"):
                continue  # URL, mailto:, in-page anchor
            path = target.split("#", 1)[0]
            if path and not (ROOT / rel).parent.joinpath(path).exists():
                bad.append(f"{rel}:{no}: link target {target!r} does not exist")
    return bad


# ---- the scanners themselves ---------------------------------------------------------------------------------
def test_reference_scanner_flags_outside_references_and_accepts_repo_files() -> None:
    bad = "\n".join([
        "see ../" + "shared/spec/model.md",
        "(spec/" + "model.md §7)",
        "# model" + ".md (seat)",
        "ros2" + ".md: QoS",
        "fixed in iss" + "ue 7, see also Iss" + "ues 4",
    ])
    found = reference_problems("compactor_ros/model/seat.py", bad)
    assert any(":1:" in f and "outside the repository" in f for f in found)
    assert any(":2:" in f and "section number" in f for f in found)
    assert any(":3:" in f for f in found) and any(":4:" in f for f in found)
    assert len([f for f in found if ":5:" in f]) == 2
    ok = "docs/architecture.md (layers); README.md; config/compactor.yaml"
    assert reference_problems("compactor_ros/model/seat.py", ok) == []
    # inside docs/ the sibling page resolves
    assert reference_problems("docs/x.md", "see [notes](architecture.md); a ros2.md elsewhere") != []
    assert reference_problems("docs/x.md", "see docs/architecture.md") == []


def test_link_scanner_flags_dangling_links_only() -> None:
    text = ("[a](architecture.md) [b](../compactor_ros/model/seat.py) [c](https://example.org/x) [d](#top)\n"
            "[e](nothere.md) `[f](not-a-link.md)`\n```\n[g](inside-code.md)\n```\n[h]: missing/ref.md\n")
    found = link_problems("docs/architecture.md", text)
    assert [f.split(": ", 1)[1] for f in found] == [
        "link target 'nothere.md' does not exist", "link target 'missing/ref.md' does not exist"]


# ---- the repository ------------------------------------------------------------------------------------------
def test_no_reference_leaves_the_repository() -> None:
    bad: list[str] = []
    for rel in tracked_files():
        if rel == SELF:
            continue
        text = _text(rel)
        if text is not None:
            bad += reference_problems(rel, text)
    assert not bad, f"{len(bad)} references outside the repository:\n" + "\n".join(bad)


def test_every_relative_markdown_link_resolves() -> None:
    bad: list[str] = []
    for rel in tracked_files():
        if rel.endswith(".md"):
            text = _text(rel)
            if text is not None:
                bad += link_problems(rel, text)
    assert not bad, "\n".join(bad)


def _code_links(page: str) -> list[tuple[str, str]]:
    """(name, target) of every link ``[`name`](../something.py)`` of a docs page."""
    text = (ROOT / "docs" / page).read_text(encoding="utf-8")
    return re.findall(r"\[`([A-Za-z_][\w.]*)(?:\(\))?`\]\((\.\./[^)#\s]+\.py)\)", text)


@pytest.mark.parametrize("page", ["model.md", "comfort.md"])
def test_every_code_link_names_a_definition_in_that_file(page: str) -> None:
    bad = []
    links = _code_links(page)
    assert links, f"docs/{page} links no code"
    for name, target in links:
        path = (ROOT / "docs" / target).resolve()
        if not path.is_file():
            bad.append(f"{name}: {target} does not exist")
            continue
        last = name.split(".")[-1]
        src = path.read_text(encoding="utf-8")
        if not re.search(rf"^\s*(?:async\s+)?(?:def|class)\s+{re.escape(last)}\b|^{re.escape(last)}\s*[:=]",
                         src, re.M):
            bad.append(f"{name}: not defined in {target}")
    assert not bad, f"docs/{page}: " + "; ".join(bad)


#: Element laws whose code a newcomer must reach from docs/model.md in one hop.
FORCE_LAWS = ("seat_force", "nss_force", "end_stop_force", "nss_static_equilibrium", "drum_soil",
              "bekker_force", "make_tracks", "build_vehicle", "static_solve", "advance")


def test_model_page_links_the_code_of_every_element_law() -> None:
    linked = {name.split(".")[-1] for name, _ in _code_links("model.md")}
    missing = [f for f in FORCE_LAWS if f not in linked]
    assert not missing, f"docs/model.md does not link {missing}"


# ---- docs/parameters.md --------------------------------------------------------------------------------------
def test_parameters_page_is_fresh() -> None:
    page = ROOT / "docs" / "parameters.md"
    assert page.read_text(encoding="utf-8") == paramdoc.generate(), (
        "docs/parameters.md is stale: run `python -m compactor_ros.paramdoc`")


def test_parameters_page_lists_every_key_with_its_value() -> None:
    text = (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8")
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `([\w.+-]+)` \| ([^|]*) \|", text, re.M)}
    params = load_config().params
    assert set(rows) == set(params)
    for key, p in params.items():
        if isinstance(p.default, (int, float)) and not isinstance(p.default, bool):
            assert float(rows[key]) == pytest.approx(p.default, rel=1e-12, abs=0.0), key


def test_paramdoc_check_fails_on_a_stale_page(tmp_path: Path) -> None:
    out = tmp_path / "parameters.md"
    assert paramdoc.main(["--output", str(out)]) == 0
    assert paramdoc.main(["--check", "--output", str(out)]) == 0
    out.write_text(out.read_text(encoding="utf-8").replace("| 85 |", "| 86 |", 1), encoding="utf-8")
    assert paramdoc.main(["--check", "--output", str(out)]) == 1

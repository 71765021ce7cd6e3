"""The repository documents itself: no reference leaves it, every Markdown link resolves, the parameter page
is fresh and docs/model.md reaches the code of every element law in one hop.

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
#: A whole-number section sign (design-note style "§7"); the paper's sections carry a decimal ("§4.2") and
#: standards and the paper are named in front ("paper §4", "ISO 2631-1 §6").
_BARE_SECTION = re.compile(r"(?<![\w.])§\s*\d{1,2}(?![\d.])")
_NAMED_SOURCE = re.compile(r"(paper|ISO|EN|clause|Annex|REP|section|Section)[\w\s,.'’()-]{0,12}$")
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


def _inside(path: Path) -> bool:
    return path.resolve().is_relative_to(ROOT)


def _resolves(rel: str, target: str) -> bool:
    """True if ``target`` names an existing path of this repository (from its root or ``rel``'s folder)."""
    return any(p.exists() and _inside(p) for p in (ROOT / target, (ROOT / rel).parent / target))


def reference_problems(rel: str, text: str) -> list[str]:
    """Every reference in ``text`` (of tracked file ``rel``) that leaves the repository or names an issue."""
    bad = []
    for no, line in enumerate(text.splitlines(), 1):
        where = f"{rel}:{no}"
        for m in _OUTSIDE.finditer(line):
            bad.append(f"{where}: path outside the repository {m.group(0)!r}")
        unresolved = [m.group(1) for m in _NOTE_REF.finditer(line) if not _resolves(rel, m.group(1))]
        for name in unresolved:
            bad.append(f"{where}: {name!r} is not a file of this repository (cite docs/...)")
        if not unresolved:
            for m in _SECTION_NO.finditer(line):
                quote = line[max(0, m.start() - 12):m.end() + 3]
                bad.append(f"{where}: design-note section number {quote!r}")
        for m in _ISSUE.finditer(line):
            bad.append(f"{where}: issue-tracker reference {m.group(0)!r}")
        if not unresolved and not _SECTION_NO.search(line):
            for m in _BARE_SECTION.finditer(line):
                if not _NAMED_SOURCE.search(line[:m.start()]):
                    bad.append(f"{where}: bare section number {line[max(0, m.start() - 20):m.end() + 3]!r}")
    return bad


def link_problems(rel: str, text: str) -> list[str]:
    """Relative Markdown links of ``text`` (a tracked .md file) that do not resolve to an existing path."""
    prose = _FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    bad = []
    for no, line in enumerate(prose.splitlines(), 1):
        line = _CODE_SPAN.sub("", line)
        targets = [m.group(1) for m in (*_MD_LINK.finditer(line), *_MD_REF_DEF.finditer(line))]
        for target in targets:
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("#"):
                continue  # URL, mailto:, in-page anchor
            path, _, anchor = target.partition("#")
            dest = (ROOT / rel).parent.joinpath(path) if path else ROOT / rel
            if not (dest.exists() and _inside(dest)):
                bad.append(f"{rel}:{no}: link target {target!r} does not exist")
            elif anchor and dest.suffix == ".md" and anchor not in heading_anchors(dest):
                bad.append(f"{rel}:{no}: {target!r}: no heading with anchor #{anchor}")
    return bad


def heading_anchors(path: Path) -> set[str]:
    """GitHub-style anchors of the headings of ``path`` (lower case, punctuation dropped, spaces to -)."""
    text = _FENCE.sub("", path.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    out = set()
    for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.M):
        slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower().replace("`", "")).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


# ---- the scanners themselves -------------------------------------------------------------------------------
def test_reference_scanner_flags_outside_references_and_accepts_repo_files() -> None:
    bad = "\n".join([
        "see ../" + "shared/spec/" + "model.md",
        "(spec/" + "model.md §7)",
        "# model" + ".md (seat)",
        "ros2" + ".md: QoS",
        "fixed in iss" + "ue 7, see also Iss" + "ues 4",
    ])
    found = reference_problems("compactor_ros/model/seat.py", bad)
    assert any(":1:" in f and "outside the repository" in f for f in found)
    assert any(":2:" in f for f in found)
    assert any("section number" in f for f in reference_problems("docs/x.md", "docs/model.md §7"))
    assert any(":3:" in f for f in found) and any(":4:" in f for f in found)
    assert len([f for f in found if ":5:" in f]) == 2
    ok = "docs/architecture.md (layers); README.md; the paper's §4.2, paper §4, ISO 2631-1 §6"
    assert reference_problems("compactor_ros/model/seat.py", ok) == []
    assert any("bare section" in f for f in reference_problems("compactor_ros/x.py", "at 1 kHz, §4)"))
    # inside docs/ the sibling page resolves
    assert reference_problems("docs/x.md", "see [notes](architecture.md); a ros2" + ".md elsewhere") != []
    assert reference_problems("docs/x.md", "see docs/architecture.md") == []


def test_link_scanner_flags_dangling_links_only() -> None:
    text = ("[a](architecture.md#layers-what-may-import-what) [b](../compactor_ros/model/seat.py)\n"
            "[c](https://example.org/x) [d](#top)\n"
            "[e](nothere.md) `[f](not-a-link.md)` [i](architecture.md#no-such-heading)\n"
            "```\n[g](inside-code.md)\n```\n[h]: missing/ref.md\n")
    found = link_problems("docs/architecture.md", text)
    assert [f.split(": ", 1)[1] for f in found] == [
        "link target 'nothere.md' does not exist",
        "'architecture.md#no-such-heading': no heading with anchor #no-such-heading",
        "link target 'missing/ref.md' does not exist"]


# ---- the repository ----------------------------------------------------------------------------------------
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
FORCE_LAWS = ("seat_force", "nss_force", "end_stop_force", "friction_force", "nss_static_equilibrium",
              "drum_soil", "bekker_force", "wheel_ground_force", "semi_active_force", "make_tracks",
              "build_vehicle", "static_solve", "advance")


def test_model_page_links_the_code_of_every_element_law() -> None:
    linked = {name.split(".")[-1] for name, _ in _code_links("model.md")}
    missing = [f for f in FORCE_LAWS if f not in linked]
    assert not missing, f"docs/model.md does not link {missing}"


# ---- docs/parameters.md ------------------------------------------------------------------------------------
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

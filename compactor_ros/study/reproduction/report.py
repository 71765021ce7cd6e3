"""The reproduction's files: REPORT.md (Markdown tables of paper vs ours), reproduction.json, runs.json."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from compactor_ros.errors import ConfigError
from compactor_ros.jsonutil import json_safe
from compactor_ros.study.calibration.calreport import _rel
from compactor_ros.study.reproduction import paper
from compactor_ros.study.reproduction.cases import MODEL_LABEL, SEAT_LABEL, Case

__all__ = ["claims_markdown", "figure_refs", "fms", "fmt", "markdown", "report_dir", "stats_label",
           "write_report"]

def fmt(x: Any, nd: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "**no**"
    if isinstance(x, (int, float)):
        if not math.isfinite(x):
            return "—"
        return f"{x:.{nd}f}"
    return str(x)


def fms(s: dict[str, Any], nd: int = 3) -> str:
    """An over-seeds entry as text: ``mean ± 95 % CI half-width`` (Student t, n − 1 dof) for a level
    quantity, ``median [min–max]`` for a frequency (never averaged), the value alone for one seed."""
    if s["n"] == 0:
        return "—"
    if s.get("statistic") == "median":
        if s["n"] == 1:
            return f"{s['median']:.{nd}f}"
        return f"{s['median']:.{nd}f} [{s['min']:.{nd}f}–{s['max']:.{nd}f}]"
    if s["n"] == 1 or s.get("ci95_half") is None:
        return f"{s['mean']:.{nd}f}"
    return f"{s['mean']:.{nd}f} ± {s['ci95_half']:.{nd}f}"


def stats_label(n: int) -> str:
    """What the ± and the brackets of :func:`fms` are, for ``n`` seeds."""
    if n < 2:
        return "one terrain seed: single values, no interval"
    return (f"mean ± 95 % CI of the mean (Student t, {n - 1} dof, n = {n} seeds); peak frequencies: median "
            "[min–max] over the seeds, never averaged")


def figure_refs() -> dict[str, Any]:
    """What the figures draw beside ours (comparison only): the paper's implied a_ws, notes naming its PSD
    numbers (Table 6 peaks, Table 8 maxima below 4 Hz), the labels and the paper's seat order."""
    models = "paper Table 6 peaks:\n" + "\n".join(
        f"{MODEL_LABEL[m]} {v['psd_peak'].value:g} at {v['psd_peak_hz'].value:g} Hz"
        for m, v in paper.TABLE6.items())
    seats = "paper Table 8 max < 4 Hz:\n" + ", ".join(
        f"{SEAT_LABEL[k]} {v.value:g}" for k, v in paper.TABLE8_PSD_BELOW_4HZ.items())
    return {"implied_aws": paper.implied_aws(), "psd_ref_models": models, "psd_ref_seats": seats,
            "model_label": dict(MODEL_LABEL), "seat_label": dict(SEAT_LABEL), "seats": tuple(paper.SEATS)}


def report_dir(out_dir: str | Path) -> Path:
    """``out_dir``, created; ConfigError naming it when it cannot be."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create directory ({exc.strerror})") from None
    return out


def write_report(out_dir: str | Path, comp: dict[str, Any], cases: Sequence[Case],
                 results: Sequence[dict[str, Any]], figures: bool = True,
                 drawn: dict[str, str] | None = None) -> dict[str, str]:
    """Write REPORT.md, reproduction.json, runs.json and PNG figures under ``out_dir`` (``drawn``: the
    figures already written there, name → path, e.g. by write_reports' workers; then none is drawn here).

    Returns
    -------
    dict
        Paths written, by kind.
    """
    out = report_dir(out_dir)
    paths: dict[str, str] = {}
    if drawn is not None:
        figs = dict(drawn)
    elif figures:
        from compactor_ros.plots.reproduction import figures as draw  # matplotlib only when drawing

        figs = draw(out, comp, cases, results, figure_refs())
    else:
        figs = {}
    paths.update(figs)
    (out / "reproduction.json").write_text(json.dumps(json_safe(comp), indent=1, allow_nan=False) + "\n")
    paths["json"] = str(out / "reproduction.json")
    runs = [{"group": c.group, "meta": c.meta, "digest": c.cfg.digest(), "metrics": r["metrics"],
             "wall_s": r.get("wall_s")} for c, r in zip(cases, results, strict=True)]
    (out / "runs.json").write_text(json.dumps(json_safe(runs), indent=1, allow_nan=False) + "\n")
    paths["runs"] = str(out / "runs.json")
    (out / "REPORT.md").write_text(markdown(comp, figs))
    paths["report"] = str(out / "REPORT.md")
    return paths


def _headlines(c: dict[str, Any]) -> list[str]:
    """A few one-line paper-vs-ours comparisons for the top of the report."""
    out = []
    pairs = c["table6"]["pairs"]
    if "1d>3d" in pairs:
        e = pairs["1d>3d"]
        out.append(f"3-D vs 1-D model, passive seat, reduction (1-D − 3-D)/1-D: a_ws paper "
                   f"{e['paper_aws_pct']:.1f} % → ours {fms(e['aws_pct'], 1)} %; max PSD paper "
                   f"{e['paper_psd_pct']:.1f} % → ours {fms(e['psd_pct'], 1)} % (Fig 8c, §4.2).")
    t8 = c["table8"]
    for key in ("sac/ideal", "nss/ideal", "sac+nss/ideal", "sac/semi-active", "sac+nss/semi-active"):
        row = t8.get(key, {})
        red = row.get("reduction_vs_sps")
        if not red:
            continue
        name = row.get("variant") or SEAT_LABEL[row["seat"]]
        if "sac" in row["seat"] and not row.get("papers_controller"):
            out.append(f"{name} vs SPS, reduction (SPS − seat)/SPS: a_ws {fms(red['aws_pct'], 1)} %, "
                       f"PSD < 4 Hz {fms(red['psd_pct'], 1)} % — no paper value for this variant (the "
                       "paper's "
                       f"{fmt(red['paper_aws_pct'], 1)} % / {fmt(red['paper_psd_pct'], 1)} % belong to its "
                       "ideal-actuator controller, the row above).")
            continue
        out.append(f"{name} vs SPS, reduction (SPS − seat)/SPS: a_ws paper {fmt(red['paper_aws_pct'], 1)} "
                   f"% → ours {fms(red['aws_pct'], 1)} %; PSD < 4 Hz paper {fmt(red['paper_psd_pct'], 1)} % "
                   f"→ ours {fms(red['psd_pct'], 1)} % (Fig 11b, Table 8).")
    if "passive/ideal" in t8:
        o = t8["passive/ideal"]["ours"]
        t6 = paper.TABLE6["3d"]
        out.append(f"3-D SPS max PSD < 4 Hz: {paper.TABLE8_PSD_BELOW_4HZ['passive'].value} (Table 8) / "
                   f"{t6['psd_peak'].value} (Table 6) m² s⁻³ → {fms(o['psd_peak_below_4hz'])} at "
                   f"{fms(o['psd_peak_below_4hz_hz'], 2)} Hz (paper {t6['psd_peak_hz'].value} Hz).")
    e = c.get("experiment")
    if e:
        out.append(f"NSS seat a_ws: measured {e['measured']}, paper's simulation {e['paper_simulated']} → "
                   f"ours {fms(e['ours_a_rms'], 4)} m/s² ({e['ours_vs_measured_pct']:.1f} % below the "
                   f"measurement, (measured − ours)/measured; the paper's simulation: "
                   f"{e['paper_difference_pct']:.1f} % below).")
    return out


def _markdown_readings(cr: dict[str, Any], w: Any) -> None:
    """The controller-readings column (reproduction/variants.py): the verdict and the side-by-side table."""
    from compactor_ros.study.reproduction.variants import markdown_table

    w(f"\n## What controller Fig 11b implies ({MODEL_LABEL.get(cr['model'], cr['model'])}, "
      "every reading of the Fuzzy-PID the text admits)\n")
    w(f"**{cr['verdict'][0].upper() + cr['verdict'][1:]}.** Each row is a named `controller.*` option "
      "(`error_signal` / `force_sign` / `actuator`; the printed law, deflection / printed / ideal, is the "
      "default); reductions of a_ws (plain r.m.s.) and of the PSD maximum below 4 Hz against the passive "
      f"seat on the same seeds, (SPS − seat)/SPS in %, mean over seeds; ✓ = within ±{cr['tolerance_pp']:g} "
      "points of the paper's value in the header; 'passive' = the force never put energy in. Computed from "
      "runs (study/reproduction/variants.py); the reasoning is in docs/reproduction.md.\n")
    w(markdown_table(cr["rows"]))
    w("")


def _markdown_side_by_side(s: dict[str, Any], w: Any) -> None:
    labs = s["labels"]
    w(f"\n## Parameter sets side by side: {', '.join(labs)}\n")
    w("Every column comes from a complete run of the same plan: "
      + "; ".join(f"`{lab}` = {_rel(s['sources'].get(lab))}" for lab in labs)
      + " (each compared set has its own full report: "
      + ", ".join(f"`{lab}/REPORT.md`" for lab in labs[1:]) + ").")
    for lab in labs[1:]:
        ch = s["changes"].get(lab, [])
        if ch:
            w(f"\n`{lab}` changes against the defaults: " + "; ".join(
                f"`{c['key']}` {c['default']} → {c['value']} ({c['tag']}, "
                f"{'admissible' if c['admissible'] else 'NOT admissible'})" for c in ch) + ".")
        if s.get("fitted", {}).get(lab):
            w(f"\n`{lab}` is a calibration fitted to {', '.join(s['fitted'][lab])}; rows marked *fit* are "
              "those quantities (in-sample), every other number in its column is out of sample.")
    w("\n| item | unit | the paper | " + " | ".join(f"ours: {lab}" for lab in labs) + " |\n|---|---|---"
      + "|---" * len(labs) + "|")
    for r in s["rows"]:
        nd = 4 if r["unit"] == "m/s²" else 3
        fit = r.get("fitted_by", [])
        cells = [fmt(r["values"][lab], nd) + (" *fit*" if lab in fit else "") for lab in labs]
        w(f"| {r['item']} | {r['unit']} | {fmt(r['paper'], nd)} | " + " | ".join(cells) + " |")
    w("\n| paper's claim | " + " | ".join(f"holds: {lab}" for lab in labs) + " |\n|---"
      + "|---" * len(labs) + "|")
    for o in s["orderings"].values():
        w(f"| {o['claim']} | " + " | ".join(fmt(o[lab]) for lab in labs) + " |")
    w("\nOrderings holding: " + ", ".join(f"{lab} {s['held'][lab]}/{s['n_orderings']}" for lab in labs)
      + ". Means over the terrain seeds (medians for the peak frequencies); the paper's a_ws are the "
      "implied values (docs/reproduction.md).\n")
    w("Mechanism of each claim, per parameter set (one line each):\n")
    for o in s["orderings"].values():
        w(f"- **{o['claim']}** ({o['source']})")
        for lab in labs:
            mech = o.get("mechanism", {}).get(lab) or ""
            w(f"  - {lab}: {'holds' if o[lab] else 'fails'} — {mech}")
    w("")


def _md_figure(name: str, figs: dict[str, str], w: Any) -> None:
    """A figure of ``figs`` as a Markdown image (PNG, SVG) or, for a PDF, a link (no viewer shows a PDF
    inline)."""
    if name not in figs:
        return
    f = Path(figs[name]).name
    w(f"\n[{name} (PDF)]({f})" if f.endswith(".pdf") else f"\n![{name}]({f})")


#: Unit of each ordering's metric, as the tables print it.
_METRIC_UNIT = {"a_rms": "m/s²", "a_w": "m/s²", "psd_peak": "m² s⁻³", "psd_peak_below_4hz": "m² s⁻³"}


def _g3(x: Any) -> str:
    return "—" if not isinstance(x, (int, float)) or not math.isfinite(x) else f"{x:.3g}"


def _name(k: str) -> str:
    return MODEL_LABEL.get(k) or SEAT_LABEL.get(k) or k


def _paper_claim_value(cid: str, source: str) -> str:
    """The paper's numbers behind one of its claims (paper.py), or what it shows instead."""
    imp = paper.implied_aws()
    if cid == "models_aws":
        vals, unit, how = imp["models"], "m/s²", " (implied)"
    elif cid == "models_psd":
        vals, unit, how = {m: v["psd_peak"].value for m, v in paper.TABLE6.items()}, "m² s⁻³", " (Table 6)"
    elif cid == "seats_aws":
        vals, unit, how = {s: imp["seats"].get(s) for s in paper.SEATS}, "m/s²", " (implied)"
    elif cid == "seats_psd":
        vals, unit, how = {s: v.value for s, v in paper.TABLE8_PSD_BELOW_4HZ.items()}, "m² s⁻³", " (Table 8)"
    else:
        return f"curves only ({source}; no numbers printed)"
    return ", ".join(f"{_name(k)} {v:.4g}" for k, v in vals.items() if v is not None) + f" {unit}{how}"


def _verdict_word(holds: Any) -> str:
    return "holds" if holds is True else "**fails**" if holds is False else "not evaluated"


def _claim_numbers(cid: str, d: dict[str, Any] | None) -> str:
    """One parameter set's result of a claim: the verdict and the numbers it rests on (from the
    ordering's entry of the comparison: values, per-seat slopes, ranges, seeds or points holding)."""
    if not d:
        return "—"
    parts = [_verdict_word(d.get("holds"))]
    if d.get("holds") is None and d.get("not_evaluated"):
        parts[0] = f"not evaluated: {d['not_evaluated']}"
    if d.get("values"):
        parts.append(", ".join(f"{_name(k)} {_g3(v)}" for k, v in d["values"].items())
                     + f" {_METRIC_UNIT.get(d.get('metric', ''), '')}".rstrip())
    if d.get("per_seat"):
        per = "km/h" if cid == "speed_rises" else "kg"
        parts.append("slope " + ", ".join(f"{_name(k)} {_g3(v.get('slope'))}"
                                          for k, v in d["per_seat"].items()) + f" m/s² per {per}")
    if d.get("range_a_rms"):
        parts.append("range " + ", ".join(f"{_name(k)} {_g3(v)}"
                                          for k, v in d["range_a_rms"].items()) + " m/s²")
    if d.get("seeds_holding"):
        parts.append(f"{d['seeds_holding']} seeds")
    if d.get("points_holding"):
        parts.append(f"{d['points_holding']} points in that order")
    return "; ".join(parts[:1]) + (": " + "; ".join(parts[1:]) if len(parts) > 1 else "")


def _overall(verdicts: dict[str, Any]) -> str:
    """The verdict over the parameter sets: the same in all, or which sets hold and which fail."""
    kinds = {lab: _verdict_word(v) for lab, v in verdicts.items()}
    if len(set(kinds.values())) == 1:
        v = next(iter(kinds.values()))
        return v if len(kinds) == 1 else f"{v} (every set)"
    out = []
    for word in ("holds", "**fails**", "not evaluated"):
        labs = [lab for lab, k in kinds.items() if k == word]
        if labs:
            out.append(f"{word}: {', '.join(labs)}")
    return "; ".join(out)


def claims_markdown(c: dict[str, Any]) -> list[str]:
    """The verdicts, first in REPORT.md (and, from a run, in docs/reproduction.md): one row per claim of
    the paper — the claim and its source, the paper's value, ours for each parameter set (verdict and
    numbers), the verdict over the sets and the mechanism in one line (the first set's, with its numbers)
    — then how many hold per set and the headline numbers. Everything comes from the comparison ``c``."""
    st = c["settings"]
    sbs = c.get("side_by_side")
    labs = list(sbs["labels"]) if sbs else ["ours"]
    L: list[str] = []
    w = L.append
    w("## Verdicts: the paper's claims, paper vs ours\n")
    sets = (", ".join(f"`{lab}` = {_rel(sbs['sources'].get(lab))}" for lab in labs) if sbs
            else "the configuration of this run")
    w(f"Parameter sets: {sets}. The paper's a_ws is compared with our plain r.m.s. `a_rms` (its eq 23); "
      f"our numbers are means over {st['seeds']} terrain seed(s) ({stats_label(st['seeds'])}; intervals in "
      "the tables below). A claim holds when the ordering or trend it states holds for the seed means; "
      "\"n/N seeds\" counts the seeds that show it on their own.\n")
    w("| claim (source) | the paper | " + " | ".join(f"ours: {lab}" if sbs else "ours" for lab in labs)
      + " | verdict | mechanism (" + labs[0] + ") |")
    w("|---|---|" + "---|" * len(labs) + "---|---|")
    held = {lab: 0 for lab in labs}
    for cid, o in c["orderings"].items():
        if sbs and cid in sbs["orderings"]:
            so = sbs["orderings"][cid]
            dets = {lab: (so.get("details") or {}).get(lab) or {"holds": so.get(lab)} for lab in labs}
        else:
            dets = {labs[0]: o}
        for lab, d in dets.items():
            held[lab] += d.get("holds") is True
        mech = (sbs["orderings"][cid]["mechanism"].get(labs[0]) if sbs and cid in sbs["orderings"]
                else o.get("mechanism")) or ""
        w(f"| {o['claim']} ({o['source']}) | {_paper_claim_value(cid, o['source'])} | "
          + " | ".join(_claim_numbers(cid, dets.get(lab)) for lab in labs)
          + f" | {_overall({lab: d.get('holds') for lab, d in dets.items()})} | {mech} |")
    n = len(c["orderings"])
    w("\nClaims holding: " + ", ".join(f"{lab} {held[lab]} of {n}" for lab in labs) + ".")
    cr = c.get("controller_readings")
    if cr:
        w(f"Fig 11b / Table 8 (the SAC and SAC+NSS reductions) under every reading of the Fuzzy-PID the text "
          f"admits: {cr['verdict']} (within ±{cr['tolerance_pp']:g} percentage points; section below).")
    w(f"\n### Headline numbers ({labs[0]}: paper → ours, a_ws = plain r.m.s., eq 23; "
      f"{stats_label(st['seeds'])})\n")
    for line in _headlines(c):
        w(f"- {line}")
    return L


def markdown(c: dict[str, Any], figs: dict[str, str]) -> str:
    """REPORT.md of the comparison ``c`` with the figures ``figs`` (name → path), section by section: the
    verdicts first (the claims table, the headline numbers), then the settings and every table."""
    L: list[str] = []
    w = L.append
    w("# Reproduction of Jiang et al. (IJAV 2023) with compactor_ros\n")
    for line in claims_markdown(c):
        w(line)
    _md_intro(c, w)
    _md_orderings(c, w)
    _md_table6(c, figs, w)
    _md_table8(c, figs, w)
    _md_experiment(c, w)
    _md_fig12(c, figs, w)
    _md_sensitivity(c, figs, w)
    _md_seed_spread(c, w)
    return "\n".join(L) + "\n"


def _md_intro(c: dict[str, Any], w: Any) -> None:
    """The title, the settings of the runs, the calibration's changes."""
    st = c["settings"]
    w("\n## Settings of the runs\n")
    w(f"Code {st['code_version']}, config digest `{st['config_digest'][:16]}`. Runs: {st['duration_s']:g} s "
      f"recorded after {st['warmup_s']:g} s warm-up, exchange {st['dt_exchange_s'] * 1e3:g} ms × "
      f"{st['substeps']} substeps, {st['speed_kmh']:g} km/h, {st['seat_mass_kg']:g} kg, ISO 8608 class "
      f"{st['terrain_class']}, controller {st['controller_law']}; terrain seeds {st['seed0']}…"
      f"{st['seed0'] + st['seeds'] - 1} for Tables 6/8 and Fig 12, seed {st['seed0']} for the sensitivity "
      "study (a paired comparison on one road).\n")
    p = st["psd"]
    w(f"- **a_ws**: {st['a_ws']}.\n- **PSD**: {p['signal']}, Welch, {p['window']} window, "
      f"{100 * p['overlap']:g} % overlap, Δf = {p['df_hz']:g} Hz, {p['averages']} averages, fs = "
      f"{p['fs_hz']:g} Hz; peak frequencies are ±Δf/2.\n- **Percentages**: {st['percent_convention']}.\n"
      f"- **Statistics over seeds**: {stats_label(st['seeds'])}; the JSON carries mean, sd (sample "
      "s.d.), ci95_low, ci95_high, ci95_half, n and the per-seed values (docs/statistics.md).\n"
      "- **Nothing from the paper is fed into the "
      "model**; the paper's numbers are printed for comparison only (`study/reproduction/paper.py`). "
      f"{c['calibration']['note']}.\n")
    if "wall_s" in c:
        w(f"- **Run time**: {c['n_runs']} runs ({c['n_unique']} distinct) in {c['wall_s']:.1f} s wall with "
          f"{c['workers']} worker(s); simulated {c['sim_seconds']:.0f} s → "
          f"{c['sim_seconds'] / max(c['wall_s'], 1e-9):.0f}× real time overall.\n")
    if c["calibration"]["changes"]:
        w("\n| changed key | default | value | tag | admissible calibration |\n|---|---|---|---|---|")
        for ch in c["calibration"]["changes"]:
            w(f"| `{ch['key']}` | {ch['default']} | {ch['value']} | {ch['tag']} | {fmt(ch['admissible'])} "
              f"({ch.get('basis', '')}) |")
        w("")

    if c.get("side_by_side"):
        _markdown_side_by_side(c["side_by_side"], w)
    if c.get("controller_readings"):
        _markdown_readings(c["controller_readings"], w)


def _md_orderings(c: dict[str, Any], w: Any) -> None:
    """The orderings the paper claims and whether they hold here."""
    w("\n## Orderings the paper claims\n\n| claim | source | holds here | detail | mechanism |\n"
      "|---|---|---|---|---|")
    for o in c["orderings"].values():
        det = o.get("seeds_holding") or o.get("points_holding") or ""
        if "seeds_holding" in o:
            det = f"{det} seeds"
        if "holds_a_w" in o:
            det += f"; with a_w: {fmt(o['holds_a_w'])}"
        if "holds_semi_active" in o:
            det += f"; semi-active SAC: {fmt(o['holds_semi_active'])}"
        if "per_seat" in o:
            det = ", ".join(f"{SEAT_LABEL.get(k, k)} {fmt(v['holds'])}"
                            + ("" if v["monotonic"] or not v["holds"] else " (not monotonic)")
                            for k, v in o["per_seat"].items())
        if "range_a_rms" in o:
            det = ", ".join(f"{SEAT_LABEL.get(k, k)} {v:.3f}" for k, v in o["range_a_rms"].items()) + " m/s²"
        w(f"| {o['claim']} | {o['source']} | {fmt(o['holds'])} | {det} | {o.get('mechanism', '')} |")


def _md_table6(c: dict[str, Any], figs: dict[str, str], w: Any) -> None:
    """Table 6 / Fig 8c: the passive seat on the three vehicle models."""
    t6 = c["table6"]
    w("\n## Table 6 and Fig 8c: passive seat on the 1-D, 2-D and 3-D models\n")
    w("| model | PSD peak f (Hz): paper / ours | max PSD (m² s⁻³): paper / ours | a_rms (eq 23) ours | "
      "implied paper a_ws | a_w (Wk) ours | max PSD < 4 Hz ours |\n|---|---|---|---|---|---|---|")
    for m, row in t6["models"].items():
        o, cm = row["ours"], row.get("compare", {})
        w(f"| {MODEL_LABEL.get(m, m)} | {fmt(cm.get('psd_peak_hz', {}).get('paper'))} / "
          f"{fms(o['psd_peak_hz'])} | {fmt(cm.get('psd_peak', {}).get('paper'))} / {fms(o['psd_peak'])} | "
          f"{fms(o['a_rms'])} | {fmt(cm.get('a_rms_vs_implied', {}).get('paper'))} | {fms(o['a_w'])} | "
          f"{fms(o['psd_peak_below_4hz'])} |")
    if t6["pairs"]:
        w("\nReductions of the finer model relative to the simpler one (baseline), "
          "(baseline − new)/baseline, per seed, then over seeds; the paper's (larger − smaller)/larger "
          "is the same number here.\n")
        w("\n| new vs baseline | a_ws reduction: paper (Fig 8c) | ours a_rms | ours a_w | max-PSD reduction: "
          "paper (§4.2) | ours |\n|---|---|---|---|---|---|")
        for k, e in t6["pairs"].items():
            a, b = k.split(">")
            w(f"| {MODEL_LABEL[b]} vs {MODEL_LABEL[a]} | {e['paper_aws_pct']:.1f} % | "
              f"{fms(e['aws_pct'], 1)} % | {fms(e['a_w_pct'], 1)} % | {e['paper_psd_pct']:.1f} % | "
              f"{fms(e['psd_pct'], 1)} % |")
    w("\nThe 'implied' a_ws are derived from the paper's percentages and its 0.2157 m/s² NSS simulation "
      "(docs/reproduction.md); the paper prints no absolute a_ws for these cases.")
    for k in ("fig8c", "fig8d"):
        _md_figure(k, figs, w)


def _md_table8(c: dict[str, Any], figs: dict[str, str], w: Any) -> None:
    """Table 8 / Fig 11b: the four seats on the 3-D model."""
    w("\n## Table 8 and Fig 11b: 3-D model, four seats; ideal and semi-active actuator\n")
    w("Reductions vs SPS are (SPS − seat)/SPS per seed, then over seeds; the paper's value is set beside "
      "its own controller (the printed Fuzzy-PID on the ideal actuator) only.\n")
    w("| seat (controller variant) | actuator | max PSD < 4 Hz (m² s⁻³): paper / ours | at f (Hz) | "
      "a_rms ours (m/s²) | implied paper a_ws (m/s²) | a_w ours (m/s²) | a_ws reduction vs SPS: paper / "
      "ours (a_rms; a_w) | PSD reduction: paper / ours | controller |\n"
      "|---|---|---|---|---|---|---|---|---|---|")
    for row in c["table8"].values():
        o, cm, red = row["ours"], row.get("compare", {}), row.get("reduction_vs_sps")
        variant_of_ours = "sac" in row["seat"] and not row.get("papers_controller")
        pa = "— (not the paper's controller)" if variant_of_ours else None
        redtxt = (f"{pa or fmt(red['paper_aws_pct'], 1)} / {fms(red['aws_pct'], 1)}; "
                  f"{fms(red['a_w_pct'], 1)} %" if red else "—")
        psdred = (f"{pa or fmt(red['paper_psd_pct'], 1)} / {fms(red['psd_pct'], 1)} %" if red else "—")
        ctl = ", ".join(f"{k} {v:.3g}" for k, v in row["controller"].items()) or "—"
        w(f"| {row.get('variant') or SEAT_LABEL.get(row['seat'], row['seat'])} | {row['actuator']} | "
          f"{fmt(cm.get('psd_peak_below_4hz', {}).get('paper'))} / {fms(o['psd_peak_below_4hz'])} | "
          f"{fms(o['psd_peak_below_4hz_hz'], 2)} | {fms(o['a_rms'])} | "
          f"{fmt(cm.get('a_rms_vs_implied', {}).get('paper'))} | {fms(o['a_w'])} | {redtxt} | {psdred} | "
          f"{ctl} |")
    w("\nNote: Table 8's SPS value (0.621) exceeds Table 6's 3-D value (0.480) although Table 6's peak lies "
      "below 4 Hz: the paper's two tables come from different runs or settings (docs/reproduction.md). "
      "Compare trends and ratios rather than absolute values. 'semi-active' replaces c_s and the ideal "
      "actuator by one dissipative damper (docs/model.md, controlled seat; the paper's controller is the "
      "ideal one).")
    for k in ("fig11b", "fig11c"):
        _md_figure(k, figs, w)


def _md_experiment(c: dict[str, Any], w: Any) -> None:
    """The experiment check (§4.3, Fig 10): the NSS seat against the measurement."""
    e = c.get("experiment")
    if e:
        w("\n## Experiment check (§4.3, Fig 10): NSS seat\n")
        w("| | a_ws (m/s²) | difference to the measurement |\n|---|---|---|")
        w(f"| measured (paper) | {e['measured']:.4f} | — |")
        w(f"| simulated (paper) | {e['paper_simulated']:.4f} | {e['paper_difference_pct']:.1f} % printed, "
          f"{e['paper_difference_pct_recomputed']:.1f} % recomputed |")
        w(f"| ours, a_rms (eq 23) | {fms(e['ours_a_rms'], 4)} | {e['ours_vs_measured_pct']:.1f} % |")
        w(f"| ours, a_w (Wk) | {fms(e['ours_a_w'], 4)} | — |")
        w(f"\nOurs vs the paper's simulation: {e['ours_vs_paper_sim_pct']:.1f} %. Differences are "
          "(reference − simulation)/reference, positive = the simulation lies below the reference: the "
          "paper's 9.6 % is (0.2385 − 0.2157)/0.2385, with the measurement as the reference.")


def _md_fig12(c: dict[str, Any], figs: dict[str, str], w: Any) -> None:
    """Fig 12: a_ws against driver mass and speed, with the trend per seat."""
    w("\n## Fig 12: a_ws vs driver mass and vs speed (3-D, ideal actuator)\n")
    for g, title, unit in (("fig12a", "driver mass", "kg"), ("fig12b", "speed", "km/h")):
        f12 = c["fig12"].get(g)
        if not f12 or not f12["curves"]:
            continue
        seats = list(f12["curves"])
        xs = f12["curves"][seats[0]]["x"]
        ns = f12["curves"][seats[0]].get("n", [1])
        w(f"\n**{title} ({unit})**, a_rms (eq 23) in m/s², {stats_label(max(ns))} [a_w mean in brackets]\n")
        w("| " + title + f" ({unit}) | " + " | ".join(SEAT_LABEL.get(s, s) for s in seats) + " |")
        w("|---" * (len(seats) + 1) + "|")

        def cell(cv: dict[str, Any], i: int) -> str:
            h = (cv.get("a_rms_ci95_half") or [None] * len(cv["x"]))[i]
            pm = f" ± {h:.3f}" if h is not None else ""
            return f"{cv['a_rms'][i]:.3f}{pm} [{cv['a_w'][i]:.3f}]"

        for i, x in enumerate(xs):
            w(f"| {x:g} | " + " | ".join(cell(f12["curves"][s], i) for s in seats) + " |")
        w("\nTrend of the seed-mean a_rms:\n\n| seat | LS slope of a_rms | range (m/s²) | range (% of mean) |"
          "\n|---|---|---|---|")
        for s in seats:
            t = f12["curves"][s]["trend_a_rms"]
            if t:
                w(f"| {SEAT_LABEL.get(s, s)} | {t['slope']:.4g} m/s² per {unit} | {t['range']:.3f} | "
                  f"{t['rel_range_pct']:.1f} |")
        _md_figure(g, figs, w)


def _md_sensitivity(c: dict[str, Any], figs: dict[str, str], w: Any) -> None:
    """The estimated parameters and the one-at-a-time sensitivity."""
    st = c["settings"]
    sens = c["sensitivity"]
    w("\n## Estimated parameters and one-at-a-time sensitivity\n")
    w("Parameters tagged `estimate` in config/compactor.yaml (the paper does not give them):\n")
    w("| key | value | unit | range / choices | provenance |\n|---|---|---|---|---|")
    for est in c["estimates"]:
        rng = est["range"] or est["choices"] or (f"limits {est['limits']}" if est["limits"] else "—")
        w(f"| `{est['key']}` | {est['value']} | {est['unit']} | {rng} | {est['why']} |")
    ref = sens["reference"]
    if sens["parameters"]:
        w(f"\nEach varied to the ends of its range (or its other choices), everything else at the defaults; "
          f"3-D, seed {st['seed0']}. Reference a_rms: "
          + ", ".join(f"{SEAT_LABEL.get(k, k)} {v['a_rms']:.4f} m/s²" for k, v in ref.items())
          + f"; SAC+NSS reduction {fmt(sens['reference_sacnss_reduction_pct'], 1)} % (paper "
          f"{paper.FIG11B_AWS_RED_PCT['sac+nss'].value} %). Sorted by the largest |change|.\n")
        w("Changes are (varied − reference)/reference, signed; the SAC+NSS reduction is (SPS − SAC+NSS)/SPS "
          "at that value.\n")
        w("| key | base | value | seat | a_rms (m/s²) | change | a_w change | PSD peak < 4 Hz at (Hz) | "
          "SAC+NSS reduction |\n|---|---|---|---|---|---|---|---|---|")
        ends = {"low": " (low end)", "high": " (high end)", "choice": " (other choice)"}
        for row in sens["parameters"]:
            for run in row["runs"]:
                red = row["sacnss_reduction_pct"].get(repr(run["value"]))
                w(f"| `{row['key']}` | {row['base']} | {run['value']}{ends.get(run.get('end'), '')} | "
                  f"{SEAT_LABEL.get(run['seat'])} | "
                  f"{run['a_rms']:.4f} | {fmt(run.get('a_rms_change_pct'), 1)} % | "
                  f"{fmt(run.get('a_w_change_pct'), 1)} % | {fmt(run['psd_peak_below_4hz_hz'], 2)} | "
                  f"{fmt(red, 1)} % |")
    one_seat = [(r["key"], sd, why) for r in sens["parameters"]
                for sd, why in r.get("not_used_for", {}).items()]
    if one_seat:
        w("\nVaried for one seat only: " + "; ".join(f"`{k}` not for {SEAT_LABEL.get(sd, sd)} ({why})"
                                                  for k, sd, why in one_seat) + ".")
    unused = [x for x in sens["not_varied"] if x.get("not_used")]
    other = [x for x in sens["not_varied"] if not x.get("not_used")]
    if unused:
        w("\nNot used by these cases (no effect, so not varied): "
          + "; ".join(f"`{x['key']}` ({x['reason']})" for x in unused) + ".")
    if other:
        w("\nNot varied: " + "; ".join(f"`{x['key']}` ({x['reason']})" for x in other) + ".")
    _md_figure("sensitivity", figs, w)


def _md_seed_spread(c: dict[str, Any], w: Any) -> None:
    """The terrain-seed spread of the headline cases."""
    st = c["settings"]
    w("\n## Terrain-seed spread\n\nThe paper shows one terrain realisation. Coefficient of variation over "
      f"{st['seeds']} seeds:\n\n| case | n | a_rms CV | max-PSD CV |\n|---|---|---|---|")
    for name, v in c["seed_spread"].items():
        w(f"| {name} | {v['n']} | {fmt(v['a_rms_cv_pct'], 1)} % | {fmt(v['psd_below_4hz_cv_pct'], 1)} % |")
    w("\nA difference between two cases smaller than about twice these spreads is not resolved by one "
      "realisation.\n")




def main(argv: Sequence[str] | None = None) -> int:
    """``python -m compactor_ros.study.reproduction.report DIR/reproduction.json``: print the verdicts
    section (:func:`claims_markdown`) of a finished run; the top of docs/reproduction.md is this output."""
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m compactor_ros.study.reproduction.report DIR/reproduction.json",
              file=sys.stderr)
        return 2
    comp = json.loads(Path(args[0]).read_text())
    print("\n".join(claims_markdown(comp)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

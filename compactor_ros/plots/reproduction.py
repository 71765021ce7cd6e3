"""The reproduction's figures (Fig 8c/8d, 11b/11c, 12a/12b and the sensitivity bars).

Error bars are the two-sided 95 % confidence interval of the seed mean (Student t, n − 1 dof;
docs/statistics.md); PSDs are drawn on 0.5–80 Hz (log axis) with the configured drum frequency marked;
legends sit outside the data. The paper's numbers drawn beside ours and the labels come in ``refs``
(:func:`compactor_ros.study.reproduction.report.figure_refs`): nothing here imports the study.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from compactor_ros import plots
from compactor_ros.plots.labels import metric_label, param_label, param_name

__all__ = ["PSD_BAND_HZ", "SENS_COLOURS", "figures"]

#: Frequency axis of the PSD figures [Hz]: the W_k band's useful part and the drum (excitation) line.
PSD_BAND_HZ = (0.5, 80.0)
#: Sensitivity bar colours by which end of the range (or other choice) gave the change.
SENS_COLOURS = {"low": "C0", "high": "C3", "choice": "C2", "other": "C7"}
#: Below this |change| [%] a row's bars are invisible; the row says so in words (a measured ~0, not a gap).
SMALL_CHANGE_PCT = 0.5
#: The two bars per case: the paper's a_ws is a plain r.m.s. (its eq 23), a_w the ISO 2631-1 W_k value.
_BARS = (("a_rms", "ours: plain r.m.s. (the paper's a_ws)"), ("a_w", "ours: weighted a_w (ISO 2631-1, W_k)"))
_PAPER_TICK = "paper (a_ws implied by its percentages)"
_ACC_LABEL = metric_label("acc")
_END_LABEL = {"low": "low end of the range", "high": "high end of the range", "choice": "other choice",
              "other": "other value"}


def _ci(s: dict[str, Any]) -> float:
    h = s.get("ci95_half")
    return float(h) if h is not None else 0.0


def _ci_label(n: int) -> str:
    return (f"error bars: 95 % CI of the mean\n(Student t, {n - 1} dof, n = {n} seeds)" if n > 1
            else "one seed: no error bars")


#: The figure parts of a reproduction, in the report's order; write_reports hands them to its workers
#: costliest first (:data:`COSTLIEST_FIRST`), one part per task, so no worker idles behind a whole report.
PARTS = ("fig8c", "fig11b", "psd", "fig12", "sensitivity")
#: Relative drawing time of the parts that take longer than one bar chart (a part not named costs 1).
_COST = {"sensitivity": 4, "psd": 3, "fig12": 2}
COSTLIEST_FIRST = tuple(sorted(PARTS, key=lambda p: -_COST.get(p, 1)))


def figures(out: Path, comp: dict[str, Any], cases: Sequence[Any], results: Sequence[dict[str, Any]],
            refs: Mapping[str, Any], parts: Sequence[str] = PARTS) -> dict[str, str]:
    """Write the reproduction's PNGs under ``out`` (only those of ``parts``, :data:`PARTS`); returns name →
    path.

    ``cases`` are the reproduction's cases (``group``, ``meta``, ``psd``), ``results`` their runs;
    ``refs``: ``model_label``, ``seat_label``, ``seats`` (the paper's seat order), ``implied_aws`` and the
    notes ``psd_ref_models`` / ``psd_ref_seats`` naming the paper's PSD numbers.
    """
    figs: dict[str, str] = {}
    nseeds = int(comp["settings"].get("seeds", 1))
    for part in parts:
        if part == "fig8c" and comp["table6"]["models"]:
            figs["fig8c"] = _fig8c(out / "fig8c.png", comp["table6"]["models"], refs, nseeds)
        elif part == "fig11b" and comp["table8"]:
            figs["fig11b"] = _fig11b(out / "fig11b.png", comp["table8"], refs, nseeds)
        elif part == "psd":
            figs.update(_psd_figures(out, comp, cases, results, refs))
        elif part == "fig12":
            figs.update(_fig12(out, comp, refs))
        elif part == "sensitivity" and comp["sensitivity"]["parameters"]:
            figs["sensitivity"] = _sensitivity_figure(out / "sensitivity.png", comp, refs)
    return figs


def _legend_outside(ax: Any, nseeds: int) -> None:
    """The legend above the bars, as wide as the axes, titled with what the error bars are."""
    plots.legend_above(ax, ncol=3, title=_ci_label(nseeds).replace("\n", " "))


def _fig8c(path: Path, t6: Mapping[str, Any], refs: Mapping[str, Any], nseeds: int) -> str:
    """Fig 8c: the passive seat's a_rms and a_w by vehicle model, the paper's implied a_ws as ticks."""
    model_label = refs["model_label"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ms = list(t6)
    x = np.arange(len(ms))
    for j, (k, lab) in enumerate(_BARS):
        ax.bar(x + (j - 0.5) * 0.35, [t6[m]["ours"][k]["mean"] for m in ms], 0.35,
               yerr=[_ci(t6[m]["ours"][k]) for m in ms], capsize=3, label=lab)
    ax.plot(x, [refs["implied_aws"]["models"].get(m, math.nan) for m in ms], "k_", ms=25, mew=2,
            label=_PAPER_TICK)
    ax.set_xticks(x, [model_label.get(m, m) + " model" for m in ms])
    ax.set_ylabel(_ACC_LABEL)
    fig.suptitle("Fig 8c: passive seat on the three vehicle models")
    _legend_outside(ax, nseeds)
    return str(plots.save(fig, path))


def _fig11b(path: Path, t8: Mapping[str, Any], refs: Mapping[str, Any], nseeds: int) -> str:
    """Fig 11b: the 3-D model's a_rms and a_w by seat and controller variant."""
    seat_label = refs["seat_label"]
    fig, ax = plt.subplots(figsize=(8.5, 4.4))
    names = list(t8)
    x = np.arange(len(names))
    for j, (k, lab) in enumerate(_BARS):
        ax.bar(x + (j - 0.5) * 0.35, [t8[n]["ours"][k]["mean"] for n in names], 0.35,
               yerr=[_ci(t8[n]["ours"][k]) for n in names], capsize=3, label=lab)
    implied = refs["implied_aws"]["seats"]
    ax.plot(x, [implied.get(t8[n]["seat"], math.nan) if t8[n]["actuator"] == "ideal" else math.nan
                for n in names], "k_", ms=20, mew=2, label=_PAPER_TICK)

    def tick(n: str) -> str:
        r = t8[n]
        lab = seat_label.get(r["seat"], r["seat"])
        if "sac" not in r["seat"]:
            return lab
        return lab + ("\nideal (paper's)" if r.get("papers_controller") else
                      f"\n{r['actuator']}\n(not paper's)")

    ax.set_xticks(x, [tick(n) for n in names], fontsize=8)
    ax.set_ylabel(_ACC_LABEL)
    fig.suptitle("Fig 11b: 3-D model, the four seats and the controller variants")
    _legend_outside(ax, nseeds)
    return str(plots.save(fig, path))


def _psd_figures(out: Path, comp: dict[str, Any], cases: Sequence[Any], results: Sequence[dict[str, Any]],
                 refs: Mapping[str, Any]) -> dict[str, str]:
    """Fig 8d (by model, passive seat) and Fig 11c (by seat, 3-D): the runs' seat PSDs overlaid."""
    figs: dict[str, str] = {}
    model_label, seat_label = refs["model_label"], refs["seat_label"]
    drum = comp["settings"].get("drum_hz")
    for name, group, lab, title in (("fig8d", "models", "model",
                                     "Fig 8d: seat acceleration PSD, passive seat, by vehicle model"),
                                    ("fig11c", "seats", "seat",
                                     "Fig 11c: seat acceleration PSD, 3-D model, by seat")):
        curves = [(c, r) for c, r in zip(cases, results, strict=True) if c.group == group and "psd" in r
                  and c.psd]
        if not curves:
            continue
        lines = {}
        for c, r in curves:
            text = (model_label.get(c.meta.get("model"), "") if lab == "model" else
                    seat_label.get(c.meta["seat"], c.meta["seat"])
                    + (" semi-active" if c.meta.get("actuator") == "semi-active" else ""))
            lines[text] = (np.asarray(r["psd"]["f"]), np.asarray(r["psd"]["G"]))
        ps = comp["settings"]["psd"]
        ref = refs["psd_ref_models"] if group == "models" else refs["psd_ref_seats"]
        note = (f"raw seat acceleration, Welch, Hann, {100 * ps['overlap']:g} % overlap, "
                f"Δf {ps['df_hz']:g} Hz, {ps['averages']} averages, terrain seed {comp['settings']['seed0']}"
                f"\n{ref}")
        figs[name] = str(plots.psd_overlay(out / f"{name}.png", lines, title=title, f_min=PSD_BAND_HZ[0],
                                           f_max=PSD_BAND_HZ[1], log_f=True, drum_hz=drum, note=note,
                                           ylabel="PSD of raw seat acceleration [m² s⁻³]"))
    return figs


def _fig12(out: Path, comp: dict[str, Any], refs: Mapping[str, Any]) -> dict[str, str]:
    """Fig 12a/12b: a_w and a_rms against driver mass / speed per seat, seed-mean with CI bars."""
    figs: dict[str, str] = {}
    for g, xl in (("fig12a", param_label("seat.mass", "kg")),
                  ("fig12b", param_label("operation.speed_kmh", "km/h"))):
        f12 = comp["fig12"].get(g)
        if not f12 or not f12["curves"]:
            continue
        curves12 = {}
        n12 = 1
        for s, cv in f12["curves"].items():
            d = dict(cv)
            n12 = max(n12, *cv.get("n", [1]))
            for k in ("a_w", "a_rms"):
                half = cv.get(f"{k}_ci95_half")
                if half is not None and any(h is not None for h in half):
                    d[f"{k}_err"] = [h if h is not None else 0.0 for h in half]
            curves12[refs["seat_label"].get(s, s)] = d
        figs[g] = str(plots.plot_metric_lines(out / f"{g}.png", curves12, xl,
                                              f"{'Fig 12a' if g == 'fig12a' else 'Fig 12b'}: 3-D model, "
                                              f"mean of {n12} terrain seed{'s' if n12 > 1 else ''}",
                                              err_label=_ci_label(n12) if n12 > 1 else None))
    return figs


def _sensitivity_figure(path: Path, comp: dict[str, Any], refs: Mapping[str, Any]) -> str:
    """Signed one-at-a-time bars, one panel per seat: each range end in its own colour; parameters the
    cases do not use are listed as "not used" rows without a bar."""
    sens = comp["sensitivity"]
    rows = sens["parameters"]
    unused = [x for x in sens.get("not_varied", []) if x.get("not_used")]
    seats = sorted({run["seat"] for r in rows for run in r["runs"]}, key=refs["seats"].index)
    keys = [r["key"] for r in rows][::-1]  # largest |change| on top
    ukeys = [x["key"] for x in unused][::-1]
    labels = [param_name(k) for k in ukeys + keys]
    n = len(labels)
    fig, axes = plt.subplots(1, len(seats), figsize=(3.6 * len(seats) + 3.8, 0.28 * n + 1.8),
                             sharey=True, squeeze=False)
    ends_seen: list[str] = []
    for ax, seat in zip(axes[0], seats, strict=True):
        for i, k in enumerate(keys):
            row = next(r for r in rows if r["key"] == k)
            runs = [run for run in row["runs"] if run["seat"] == seat]
            if not runs:
                why = row.get("not_used_for", {}).get(seat)
                ax.text(0.0, len(ukeys) + i, "  not used by this seat" if why and why != "not varied"
                        else "  not varied for this seat", va="center", fontsize=7, color="0.35",
                        style="italic")
            elif max(abs(run.get("a_rms_change_pct", 0.0)) for run in runs) < SMALL_CHANGE_PCT:
                ax.text(0.0, len(ukeys) + i, f"  |change| < {SMALL_CHANGE_PCT:g} %", va="center",
                        fontsize=6, color="0.35")
            h = 0.8 / max(len(runs), 1)
            for j, run in enumerate(sorted(runs, key=lambda r: ("low", "high", "choice", "other")
                                           .index(r.get("end", "other")))):
                end = run.get("end", "other")
                if end not in ends_seen:
                    ends_seen.append(end)
                v = run.get("a_rms_change_pct", math.nan)
                y = len(ukeys) + i + (j - (len(runs) - 1) / 2) * h
                ax.barh(y, v, h, color=SENS_COLOURS[end], gid=f"sens:{seat}:{k}:{end}")
        for i, _ in enumerate(ukeys):
            ax.text(0.0, i, "  not used", va="center", fontsize=7, color="0.35", style="italic")
        if ukeys:
            ax.axhspan(-0.5, len(ukeys) - 0.5, color="0.93", zorder=0)
        ax.axvline(0, color="k", lw=0.6)
        ax.grid(axis="x", alpha=0.3)
        ax.set_title(refs["seat_label"].get(seat, seat), fontsize=10)
        ax.set_xlabel("Change of the seat acceleration r.m.s. [%]\n(varied − reference)/reference")
    axes[0, 0].set_yticks(range(n), labels, fontsize=7)
    axes[0, 0].set_ylim(-0.6, n - 0.4)
    handles = [Patch(color=SENS_COLOURS[e], label=_END_LABEL[e]) for e in ("low", "high", "choice", "other")
               if e in ends_seen]
    if ukeys:
        handles.append(Patch(color="0.93", label="not used by these cases\n(no effect: not varied)"))
    axes[0, -1].legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                       borderaxespad=0.0)
    fig.suptitle(f"One-at-a-time sensitivity ({refs['model_label'].get(comp['settings']['seat_model'], '')}, "
                 f"seed {comp['settings']['seed0']})")
    return str(plots.save(fig, path))

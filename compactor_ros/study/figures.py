"""The reproduction's PNG figures (Fig 8c/8d, 11b/11c, 12a/12b and the sensitivity bars)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from compactor_ros.plots import plot_metric_lines, psd_overlay
from compactor_ros.study import paper
from compactor_ros.study.cases import MODEL_LABEL, SEAT_LABEL, Case

__all__ = ["figures"]


def figures(out: Path, comp: dict[str, Any], cases: Sequence[Case], results: Sequence[dict[str, Any]]
            ) -> dict[str, str]:
    """Write the reproduction's PNGs under ``out``; returns name → path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from compactor_ros.plots import save as save_png

    figs: dict[str, str] = {}

    def save(fig: Any, name: str) -> None:
        figs[name] = str(save_png(fig, out / f"{name}.png"))

    imp = paper.implied_aws()
    t6 = comp["table6"]["models"]
    if t6:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        ms = list(t6)
        x = np.arange(len(ms))
        for j, (k, lab) in enumerate((("a_rms", "ours a_rms (eq 23)"), ("a_w", "ours a_w (Wk)"))):
            ax.bar(x + (j - 0.5) * 0.35, [t6[m]["ours"][k]["mean"] for m in ms], 0.35,
                   yerr=[t6[m]["ours"][k]["std"] for m in ms], capsize=3, label=lab)
        ax.plot(x, [imp["models"].get(m, math.nan) for m in ms], "k_", ms=25, mew=2,
                label="paper (implied a_ws)")
        ax.set_xticks(x, [MODEL_LABEL.get(m, m) for m in ms])
        ax.set_ylabel("seat acceleration (m/s²)")
        ax.set_title("Fig 8c: passive seat, a_ws by vehicle model")
        ax.legend(fontsize=8)
        save(fig, "fig8c")
    t8 = comp["table8"]
    if t8:
        fig, ax = plt.subplots(figsize=(7, 3.6))
        names = list(t8)
        x = np.arange(len(names))
        for j, (k, lab) in enumerate((("a_rms", "ours a_rms (eq 23)"), ("a_w", "ours a_w (Wk)"))):
            ax.bar(x + (j - 0.5) * 0.35, [t8[n]["ours"][k]["mean"] for n in names], 0.35,
                   yerr=[t8[n]["ours"][k]["std"] for n in names], capsize=3, label=lab)
        ax.plot(x, [imp["seats"].get(t8[n]["seat"], math.nan) if t8[n]["actuator"] == "ideal" else math.nan
                    for n in names], "k_", ms=20, mew=2, label="paper (implied a_ws)")
        ax.set_xticks(x, [SEAT_LABEL.get(t8[n]["seat"]) + ("\nsemi-active" if t8[n]["actuator"] != "ideal"
                                                           else "") for n in names], fontsize=8)
        ax.set_ylabel("seat acceleration (m/s²)")
        ax.set_title("Fig 11b: 3-D model, a_ws by seat")
        ax.legend(fontsize=8)
        save(fig, "fig11b")
    for name, group, lab, title in (("fig8d", "models", "model", "Fig 8d: PSD, passive seat"),
                                    ("fig11c", "seats", "seat", "Fig 11c: PSD, 3-D model")):
        curves = [(c, r) for c, r in zip(cases, results, strict=True) if c.group == group and "psd" in r
                  and c.psd]
        if not curves:
            continue
        lines = {}
        for c, r in curves:
            text = (MODEL_LABEL.get(c.meta.get("model"), "") if lab == "model" else
                    SEAT_LABEL.get(c.meta["seat"], c.meta["seat"])
                    + (" semi-active" if c.meta.get("actuator") == "semi-active" else ""))
            lines[text] = (np.asarray(r["psd"]["f"]), np.asarray(r["psd"]["G"]))
        ps = comp["settings"]["psd"]
        if group == "models":
            ref = "paper Table 6 peaks: " + ", ".join(
                f"{MODEL_LABEL[m]} {v['psd_peak'].value:g} at {v['psd_peak_hz'].value:g} Hz"
                for m, v in paper.TABLE6.items())
        else:
            ref = "paper Table 8 max < 4 Hz: " + ", ".join(
                f"{SEAT_LABEL[k]} {v.value:g}" for k, v in paper.TABLE8_PSD_BELOW_4HZ.items())
        note = (f"raw seat acceleration, Welch Hann {100 * ps['overlap']:g} %, df {ps['df_hz']:g} Hz, "
                f"{ps['averages']} avg, seed {comp['settings']['seed0']}\n{ref}")
        figs[name] = str(psd_overlay(out / f"{name}.png", lines, title=title, f_max=10.0, note=note,
                                     ylabel="PSD of raw seat acceleration [m² s⁻³]"))
    for g, xl in (("fig12a", "driver mass (kg)"), ("fig12b", "speed (km/h)")):
        f12 = comp["fig12"].get(g)
        if not f12 or not f12["curves"]:
            continue
        figs[g] = str(plot_metric_lines(out / f"{g}.png",
                                        {SEAT_LABEL.get(s, s): cv for s, cv in f12["curves"].items()}, xl,
                                        f"{'Fig 12a' if g == 'fig12a' else 'Fig 12b'}: 3-D model"))
    sens = comp["sensitivity"]["parameters"]
    if sens:
        fig, ax = plt.subplots(figsize=(7, 0.3 * len(sens) + 1.5))
        keys = [r["key"] for r in sens][::-1]
        from matplotlib.patches import Patch

        seats = sorted({run["seat"] for r in sens for run in r["runs"]}, key=paper.SEATS.index)
        cols = {s: f"C{j}" for j, s in enumerate(seats)}
        h = 0.8 / max(len(seats), 1)
        for j, seat in enumerate(seats):
            off = (j - (len(seats) - 1) / 2) * h
            for i, k in enumerate(keys):
                row = next(r for r in sens if r["key"] == k)
                for run in row["runs"]:  # both range ends on one row: the bars show the spread
                    if run["seat"] == seat:
                        ax.barh(i + off, run.get("a_rms_change_pct", math.nan), h, color=cols[seat],
                                alpha=0.6)
        ax.set_yticks(range(len(keys)), keys, fontsize=7)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlabel("change of a_rms (eq 23) at the range ends / other choice (%)")
        ax.set_title(f"One-at-a-time sensitivity ({MODEL_LABEL.get(comp['settings']['seat_model'], '')})")
        ax.legend(handles=[Patch(color=cols[s], alpha=0.6, label=SEAT_LABEL.get(s, s)) for s in seats],
                  fontsize=8)
        save(fig, "sensitivity")
    return figs



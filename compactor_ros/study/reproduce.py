"""``compactor reproduce``: run every case the paper reports and compare with its numbers.

Case list (model.md §11; the paper's values in :mod:`compactor_ros.study.paper` are only printed beside ours):

* **models** — passive seat on the 1-D, 2-D and 3-D models × terrain seeds (Table 6, Fig 8c, §4.2);
* **seats** — the four seats on the 3-D model × seeds, ideal actuator, plus SAC and SAC+NSS with the
  semi-active (dissipative) actuator (Table 8, Fig 11b, §4.4); the NSS case is also the experiment check
  (§4.3);
* **fig12a / fig12b** — the four seats vs driver mass 60–110 kg and vs speed 1–6 km/h (§4.5);
* **sensitivity** — one-at-a-time: every ``estimate`` parameter of the config that has a stated ``range``
  (or a choice) is set to each end of it (or to its other choices), for the headline seats.

Nothing is calibrated: the runs use the configuration as given (defaults + ``--config`` + ``--set``); the
report lists every value that differs from the defaults and says whether it is an ``estimate`` inside its
range (the only admissible calibration, model.md §10). Metrics come from
:func:`compactor_ros.comfort.evaluate` on the recorded seat acceleration: ``a_rms`` is the paper's plain
r.m.s. (eq 23, the primary comparison), ``a_w`` the ISO 2631-1 W_k-weighted value. PSDs are of the raw
(unweighted) seat acceleration, Welch/Hann as configured (iso2631.md §9).
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from compactor_ros.config import Config, load_config
from compactor_ros.errors import ConfigError
from compactor_ros.study import paper
from compactor_ros.study.paper import pct
from compactor_ros.study.runner import Progress, run_configs

__all__ = [
    "INACTIVE",
    "Case",
    "Plan",
    "analyse",
    "build_cases",
    "estimate_parameters",
    "reproduce",
    "side_by_side",
    "write_report",
]

SEAT_LABEL = {"passive": "SPS", "sac": "SAC", "nss": "NSS", "sac+nss": "SAC+NSS"}
MODEL_LABEL = {"1d": "1-D", "2d": "2-D", "3d": "3-D"}
#: Primary and secondary a_ws: the paper's plain r.m.s. (eq 23) and the ISO W_k-weighted a_w.
AWS = ("a_rms", "a_w")
PSD_FMAX = 20.0  # Hz kept of each stored PSD curve (figures)


@dataclass(frozen=True)
class Plan:
    """What ``reproduce`` runs (defaults: the full paper grids at the config's run length).

    Attributes
    ----------
    duration_s, warmup_s
        Recorded interval and warm-up [s]; ``None`` keeps the config's values.
    seeds
        Terrain seeds for the Table 6 / Table 8 cases (``run.seed`` + 0 … seeds−1); the Fig 12 and
        sensitivity runs use the first seed only, as the paper shows one realisation.
    models
        Vehicle models of the Table 6 cases.
    seat_model
        Vehicle model of the Table 8, Fig 12 and sensitivity cases (the paper: 3-D).
    seats
        Seats of the Table 8 and Fig 12 cases.
    semi_active
        Also run SAC and SAC+NSS with ``controller.actuator = semi-active``.
    masses, speeds
        Fig 12a/b grids [kg], [km/h].
    sensitivity
        Keys for the one-at-a-time study; ``None`` = every active ``estimate`` with a range or choices.
    sensitivity_seats
        Seats whose headline a_ws the sensitivity study varies.
    """

    duration_s: float | None = None
    warmup_s: float | None = None
    seeds: int = 3
    models: tuple[str, ...] = paper.MODELS
    seat_model: str = "3d"
    seats: tuple[str, ...] = paper.SEATS
    semi_active: bool = True
    masses: tuple[float, ...] = paper.FIG12_MASSES_KG
    speeds: tuple[float, ...] = paper.FIG12_SPEEDS_KMH
    sensitivity: tuple[str, ...] | None = None
    sensitivity_seats: tuple[str, ...] = ("passive", "sac+nss")

    @classmethod
    def quick(cls) -> Plan:
        """Shorter runs and coarser grids (``--quick``): 20 s records, 2 seeds, 3-point Fig 12 grids."""
        return cls(duration_s=20.0, warmup_s=5.0, seeds=2, masses=(60.0, 85.0, 110.0),
                   speeds=(1.0, 3.5, 6.0))


@dataclass(frozen=True)
class Case:
    """One run of the reproduction: its group, full configuration and descriptive coordinates."""

    group: str
    cfg: Config
    meta: dict[str, Any] = field(default_factory=dict)
    psd: bool = False


# Parameters that have no effect in a configuration, by the config records' own "why" text
# (config/compactor.yaml): key prefix → (predicate on (cfg, seat) that makes it active, reason).
INACTIVE: dict[str, tuple[Any, str]] = {
    "vehicle.articulation.": (lambda c, s: c.get("vehicle.articulation.mode") == "penalty",
                              "articulation.mode is 'constraint' (penalty spring unused)"),
    "seat.nss.m_adj": (lambda c, s: "nss" in s and c.get("seat.nss.preload") == "fixed",
                       "seat.nss.preload is 'adjusted' (m_adj = driver mass)"),
    "seat.nss.preload": (lambda c, s: "nss" in s and c.get("seat.nss.m_adj") != c.get("seat.mass"),
                         "'fixed' with m_adj = seat.mass equals 'adjusted' (Fig 12a shows mass effects)"),
    "controller.f_max": (lambda c, s: "sac" in s and c.get("controller.actuator") == "semi-active",
                         "ideal actuator (semi-active force limit unused)"),
    "controller.c_min_factor": (lambda c, s: "sac" in s and c.get("controller.actuator") == "semi-active",
                                "ideal actuator (semi-active off-state unused)"),
    "controller.skyhook_c": (lambda c, s: "sac" in s and c.get("controller.law") == "skyhook",
                             "controller.law is 'fuzzy-pid'"),
    "controller.": (lambda c, s: "sac" in s, "no controller on this seat"),
    # model.md §2/§6: the 1-D model has no wheels and no rotations; 1-D and 2-D have no roll, use track 1
    "vehicle.tyre.": (lambda c, s: c.get("run.model") != "1d", "the 1-D model has no wheels"),
    "soil.wheel.": (lambda c, s: c.get("run.model") != "1d", "the 1-D model has no wheels"),
    "vehicle.inertia.cab_pitch": (lambda c, s: c.get("run.model") != "1d", "the 1-D model has no pitch"),
    "vehicle.inertia.rear_pitch": (lambda c, s: c.get("run.model") != "1d", "the 1-D model has no pitch"),
    "vehicle.inertia.front_pitch": (lambda c, s: c.get("run.model") != "1d", "the 1-D model has no pitch"),
    "vehicle.inertia.": (lambda c, s: c.get("run.model") == "3d", "roll exists in the 3-D model only"),
    "vehicle.geometry.cab_cg_y": (lambda c, s: c.get("run.model") == "3d", "lateral offsets: 3-D only"),
    "vehicle.geometry.seat_y_sign": (lambda c, s: c.get("run.model") == "3d", "lateral offsets: 3-D only"),
    "vehicle.geometry.seat_x_sign": (lambda c, s: c.get("run.model") != "1d", "the 1-D model has no pitch"),
    "terrain.tracks": (lambda c, s: c.get("run.model") == "3d", "1-D and 2-D use track 1 only"),
    "seat.nss.": (lambda c, s: "nss" in s, "no NSS on this seat"),
}


def _inactive_reason(cfg: Config, key: str, seat: str) -> str | None:
    for prefix, (active, why) in INACTIVE.items():
        if key == prefix or (prefix.endswith(".") and key.startswith(prefix)):
            return None if active(cfg, seat) else why
    return None


def estimate_parameters(cfg: Config) -> list[dict[str, Any]]:
    """Every ``estimate`` parameter: value, unit, range/limits/choices and provenance (config records)."""
    out = []
    for key, p in cfg.params.items():
        if p.tag != "estimate":
            continue
        out.append({
            "key": key, "value": cfg.get(key), "default": p.default, "unit": p.unit,
            "range": list(p.range) if p.range else None, "limits": list(p.limits) if p.limits else None,
            "choices": list(p.choices) if p.choices else None, "why": p.why,
        })
    return out


def _sens_values(cfg: Config, key: str) -> tuple[list[Any], str]:
    """Values of a one-at-a-time variation: the range ends, or the other choices."""
    p = cfg.param(key)
    cur = cfg.get(key)
    if p.choices is not None:
        return [c for c in p.choices if c != cur], "choices"
    if p.range is not None:
        return [v for v in (p.range[0], p.range[1]) if v != cur] or [p.range[0]], "range"
    return [], ""


def _base(cfg: Config, plan: Plan) -> Config:
    ov: dict[str, Any] = {}
    if plan.duration_s is not None:
        ov["run.duration_s"] = plan.duration_s
    if plan.warmup_s is not None:
        ov["run.warmup_s"] = plan.warmup_s
    return cfg.with_overrides(ov) if ov else cfg


def build_cases(cfg: Config, plan: Plan) -> list[Case]:
    """The full case list of one reproduction (configs validated; nothing run yet)."""
    base = _base(cfg, plan)
    seed0 = int(base.get("run.seed"))
    seeds = [seed0 + i for i in range(max(1, plan.seeds))]
    cases: list[Case] = []
    for model in plan.models:  # Table 6, Fig 8c
        for s in seeds:
            c = base.with_overrides({"run.model": model, "run.seat": "passive", "run.seed": s})
            cases.append(Case("models", c, {"model": model, "seed": s}, psd=s == seed0))
    variants = [(seat, "ideal") for seat in plan.seats]
    if plan.semi_active:
        variants += [(seat, "semi-active") for seat in plan.seats if "sac" in seat]
    for seat, act in variants:  # Table 8, Fig 11b, §4.3
        for s in seeds:
            c = base.with_overrides({"run.model": plan.seat_model, "run.seat": seat,
                                     "controller.actuator": act, "run.seed": s})
            cases.append(Case("seats", c, {"seat": seat, "actuator": act, "seed": s}, psd=s == seed0))
    for group, key, values in (("fig12a", "seat.mass", plan.masses),
                               ("fig12b", "operation.speed_kmh", plan.speeds)):
        for seat in plan.seats:
            for v in values:
                c = base.with_overrides({"run.model": plan.seat_model, "run.seat": seat,
                                         "controller.actuator": "ideal", key: v})
                cases.append(Case(group, c, {"seat": seat, "key": key, "value": v}))
    keys = plan.sensitivity
    if keys is None:
        keys = tuple(e["key"] for e in estimate_parameters(base) if _sens_values(base, e["key"])[0])
    for key in keys:
        key = base.param(key).key
        for seat in plan.sensitivity_seats:
            sc = base.with_overrides({"run.model": plan.seat_model, "run.seat": seat,
                                      "controller.actuator": "ideal"})
            if _inactive_reason(sc, key, seat) is not None:
                continue
            vals, _ = _sens_values(sc, key)
            for v in vals:
                cases.append(Case("sensitivity", sc.with_overrides({key: v}),
                                  {"seat": seat, "key": key, "value": v}))
    return cases


# --- analysis ---------------------------------------------------------------------------------------

def _stat(xs: Sequence[float]) -> dict[str, float]:
    a = np.asarray([x for x in xs if x is not None and math.isfinite(x)], dtype=float)
    if a.size == 0:
        return {"mean": math.nan, "std": math.nan, "min": math.nan, "max": math.nan, "n": 0}
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
            "min": float(a.min()), "max": float(a.max()), "n": int(a.size)}


def _m(res: dict[str, Any], name: str) -> float:
    v = res["metrics"].get(name)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def _cmp(ours: float, ref: float) -> dict[str, float]:
    return {"paper": ref, "ours": ours, "diff": ours - ref,
            "rel_pct": 100.0 * (ours - ref) / ref if ref else math.nan}


def _decreasing(vals: Sequence[float]) -> bool:
    return all(a > b for a, b in itertools.pairwise(vals))


def _trend(x: Sequence[float], y: Sequence[float]) -> dict[str, Any]:
    xa, ya = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(ya)
    slope = float(np.polyfit(xa[ok], ya[ok], 1)[0]) if ok.sum() >= 2 else math.nan
    d = np.diff(ya)
    return {"slope": slope, "first": float(ya[0]), "last": float(ya[-1]),
            "range": float(np.nanmax(ya) - np.nanmin(ya)),
            "rel_range_pct": float(100 * (np.nanmax(ya) - np.nanmin(ya)) / np.nanmean(ya)),
            "rising_steps": int((d > 0).sum()), "falling_steps": int((d < 0).sum())}


def analyse(cfg: Config, plan: Plan, cases: Sequence[Case], results: Sequence[dict[str, Any]]
            ) -> dict[str, Any]:
    """Compare the runs with the paper: the machine-readable content of REPORT.md.

    Every "ours" number is computed here from ``results`` (one per case); the paper's come from
    :mod:`compactor_ros.study.paper`.
    """
    by: dict[str, list[tuple[Case, dict[str, Any]]]] = {}
    for c, r in zip(cases, results, strict=True):
        by.setdefault(c.group, []).append((c, r))
    base = _base(cfg, plan)
    seed0 = int(base.get("run.seed"))
    out: dict[str, Any] = {"settings": _settings(base, plan), "paper_source": "Jiang et al., IJAV 2023"}
    orderings: dict[str, Any] = {}

    # Table 6 / Fig 8c ------------------------------------------------------------------------------
    models = [m for m in plan.models]
    per_model: dict[str, dict[int, dict[str, Any]]] = {}
    for c, r in by.get("models", []):
        per_model.setdefault(c.meta["model"], {})[c.meta["seed"]] = r
    t6: dict[str, Any] = {}
    for m in models:
        runs = per_model.get(m, {})
        ours = {k: _stat([_m(r, k) for r in runs.values()]) for k in
                ("psd_peak_hz", "psd_peak", "psd_peak_below_4hz_hz", "psd_peak_below_4hz", *AWS)}
        row: dict[str, Any] = {"ours": ours}
        if m in paper.TABLE6:
            row["compare"] = {k: _cmp(ours[k]["mean"], paper.TABLE6[m][k].value)
                              for k in ("psd_peak_hz", "psd_peak")}
            row["compare"]["a_rms_vs_implied"] = _cmp(ours["a_rms"]["mean"], paper.implied_aws()["models"][m])
        t6[m] = row
    pairs = {}
    for (a, b), rep in paper.FIG8C_AWS_PCT.items():
        if a in per_model and b in per_model:
            seeds = sorted(set(per_model[a]) & set(per_model[b]))
            entry = {"paper_aws_pct": rep.value, "paper_psd_pct": paper.SEC42_PSD_PCT[(a, b)].value}
            for k, name in (("a_rms", "aws_pct"), ("a_w", "a_w_pct"), ("psd_peak", "psd_pct")):
                entry[name] = _stat([pct(_m(per_model[a][s], k), _m(per_model[b][s], k)) for s in seeds])
            pairs[f"{a}>{b}"] = entry
    out["table6"] = {"models": t6, "pairs": pairs}
    mods = [m for m in ("1d", "2d", "3d") if m in per_model]  # the claimed order, models that ran
    if len(mods) >= 2:
        common = sorted(set.intersection(*(set(per_model[m]) for m in mods)))
        for cid, k in (("models_aws", "a_rms"), ("models_psd", "psd_peak")):
            means = [t6[m]["ours"][k]["mean"] for m in mods]
            per_seed = [_decreasing([_m(per_model[m][s], k) for m in mods]) for s in common]
            o = {"holds": _decreasing(means), "values": dict(zip(mods, means, strict=True)),
                 "metric": k, "seeds_holding": f"{sum(per_seed)}/{len(per_seed)}"}
            if k == "a_rms":
                o["holds_a_w"] = _decreasing([t6[m]["ours"]["a_w"]["mean"] for m in mods])
            orderings[cid] = o

    # Table 8 / Fig 11b / experiment -----------------------------------------------------------------
    per_seat: dict[tuple[str, str], dict[int, dict[str, Any]]] = {}
    for c, r in by.get("seats", []):
        per_seat.setdefault((c.meta["seat"], c.meta["actuator"]), {})[c.meta["seed"]] = r
    t8: dict[str, Any] = {}
    sps = per_seat.get(("passive", "ideal"), {})
    for (seat, act), runs in per_seat.items():
        ours = {k: _stat([_m(r, k) for r in runs.values()]) for k in
                ("psd_peak_below_4hz", "psd_peak_below_4hz_hz", "psd_peak", "psd_peak_hz", *AWS)}
        row = {"seat": seat, "actuator": act, "ours": ours,
               "controller": _controller_stats([r for r in runs.values()])}
        if seat in paper.TABLE8_PSD_BELOW_4HZ:
            row["compare"] = {
                "psd_peak_below_4hz": _cmp(ours["psd_peak_below_4hz"]["mean"],
                                           paper.TABLE8_PSD_BELOW_4HZ[seat].value),
                "a_rms_vs_implied": _cmp(ours["a_rms"]["mean"], paper.implied_aws()["seats"][seat]),
            }
        if seat != "passive" and sps:
            seeds = sorted(set(runs) & set(sps))
            row["reduction_vs_sps"] = {
                "aws_pct": _stat([pct(_m(sps[s], "a_rms"), _m(runs[s], "a_rms")) for s in seeds]),
                "a_w_pct": _stat([pct(_m(sps[s], "a_w"), _m(runs[s], "a_w")) for s in seeds]),
                "psd_pct": _stat([pct(_m(sps[s], "psd_peak_below_4hz"), _m(runs[s], "psd_peak_below_4hz"))
                                  for s in seeds]),
                "paper_aws_pct": paper.FIG11B_AWS_RED_PCT[seat].value if seat in paper.FIG11B_AWS_RED_PCT
                else None,
                "paper_psd_pct": paper.SEC44_PSD_RED_PCT[seat].value if seat in paper.SEC44_PSD_RED_PCT
                else None,
            }
        t8[f"{seat}/{act}"] = row
    out["table8"] = t8
    order = [s for s in ("passive", "sac", "nss", "sac+nss") if (s, "ideal") in per_seat]
    if len(order) == 4:
        for cid, k in (("seats_aws", "a_rms"), ("seats_psd", "psd_peak_below_4hz")):
            means = [t8[f"{s}/ideal"]["ours"][k]["mean"] for s in order]
            seeds = sorted(set.intersection(*(set(per_seat[(s, "ideal")]) for s in order)))
            per_seed = [_decreasing([_m(per_seat[(s, "ideal")][sd], k) for s in order]) for sd in seeds]
            o = {"holds": _decreasing(means), "values": dict(zip(order, means, strict=True)), "metric": k,
                 "seeds_holding": f"{sum(per_seed)}/{len(per_seed)}"}
            if k == "a_rms":
                o["holds_a_w"] = _decreasing([t8[f"{s}/ideal"]["ours"]["a_w"]["mean"] for s in order])
            if plan.semi_active and all((s, "semi-active") in per_seat for s in ("sac", "sac+nss")):
                semi = {"passive": means[0], "sac": t8["sac/semi-active"]["ours"][k]["mean"],
                        "nss": means[2], "sac+nss": t8["sac+nss/semi-active"]["ours"][k]["mean"]}
                o["holds_semi_active"] = _decreasing([semi[s] for s in order])
            orderings[cid] = o
    nss = per_seat.get(("nss", "ideal"))
    if nss:
        ours_nss = _stat([_m(r, "a_rms") for r in nss.values()])
        meas = paper.EXPERIMENT["measured_aws"].value
        sim = paper.EXPERIMENT["simulated_aws"].value
        out["experiment"] = {
            "measured": meas, "paper_simulated": sim,
            "paper_difference_pct": paper.EXPERIMENT["difference_pct"].value,
            "paper_difference_pct_recomputed": pct(max(meas, sim), min(meas, sim)),
            "ours_a_rms": ours_nss, "ours_a_w": _stat([_m(r, "a_w") for r in nss.values()]),
            "ours_vs_measured_pct": pct(max(meas, ours_nss["mean"]), min(meas, ours_nss["mean"])),
            "ours_vs_paper_sim_pct": pct(max(sim, ours_nss["mean"]), min(sim, ours_nss["mean"])),
            "model": plan.seat_model, "seed_note": "NSS 3-D case of Table 8 (the paper's Fig 10 simulation)",
        }

    # Fig 12 ------------------------------------------------------------------------------------------
    fig12: dict[str, Any] = {}
    for group, key in (("fig12a", "seat.mass"), ("fig12b", "operation.speed_kmh")):
        curves: dict[str, Any] = {}
        for c, r in by.get(group, []):
            cv = curves.setdefault(c.meta["seat"], {"x": [], "a_rms": [], "a_w": [],
                                                    "psd_peak_below_4hz": []})
            cv["x"].append(c.meta["value"])
            for k in ("a_rms", "a_w", "psd_peak_below_4hz"):
                cv[k].append(_m(r, k))
        for cv in curves.values():
            idx = np.argsort(cv["x"])
            for k in list(cv):
                cv[k] = [cv[k][i] for i in idx]
            cv["trend_a_rms"] = _trend(cv["x"], cv["a_rms"]) if len(cv["x"]) > 1 else None
            cv["trend_a_w"] = _trend(cv["x"], cv["a_w"]) if len(cv["x"]) > 1 else None
        fig12[group] = {"key": key, "curves": curves}
    out["fig12"] = fig12
    _fig12_orderings(fig12, orderings)

    # sensitivity -------------------------------------------------------------------------------------
    out["sensitivity"] = _sensitivity(base, plan, by, per_seat, seed0)
    out["estimates"] = estimate_parameters(base)
    out["calibration"] = _calibration(cfg)
    out["orderings"] = {c.id: {"claim": c.text, "source": c.source, **orderings[c.id]}
                        for c in paper.ORDERINGS if c.id in orderings}
    out["seed_spread"] = _seed_spread(t6, t8)
    return out


def _fig12_orderings(fig12: dict[str, Any], orderings: dict[str, Any]) -> None:
    a = fig12.get("fig12a", {}).get("curves", {})
    b = fig12.get("fig12b", {}).get("curves", {})
    seats = [s for s in ("passive", "sac", "nss", "sac+nss") if s in a]

    def holds_dir(curves: dict[str, Any], sign: int) -> dict[str, Any]:
        per = {}
        for s, cv in curves.items():
            t = cv.get("trend_a_rms")
            if t is None:
                continue
            ok = sign * t["slope"] > 0 and sign * (t["last"] - t["first"]) > 0
            per[s] = {"holds": bool(ok), "monotonic": (t["falling_steps"] if sign < 0 else t["rising_steps"])
                      == len(cv["x"]) - 1, "slope": t["slope"]}
        return {"holds": bool(per) and all(p["holds"] for p in per.values()), "per_seat": per,
                "metric": "a_rms"}

    if a and all(len(cv["x"]) > 1 for cv in a.values()):
        orderings["mass_falls"] = holds_dir(a, -1)
        rng = {s: a[s]["trend_a_rms"]["range"] for s in a}
        orderings["mass_most_sps"] = {"holds": "passive" in rng and max(rng, key=rng.get) == "passive",
                                      "range_a_rms": rng}
        if "sac+nss" in rng:
            orderings["sacnss_flattest"] = {"holds": min(rng, key=rng.get) == "sac+nss", "range_a_rms": rng}
    if b and all(len(cv["x"]) > 1 for cv in b.values()):
        orderings["speed_rises"] = holds_dir(b, +1)
    if len(seats) == 4 and all(s in b for s in seats):
        n_ok = n = 0
        for curves in (a, b):
            for i in range(len(curves[seats[0]]["x"])):
                n += 1
                n_ok += _decreasing([curves[s]["a_rms"][i] for s in seats])
        orderings["fig12_order"] = {"holds": n_ok == n, "points_holding": f"{n_ok}/{n}", "metric": "a_rms"}


def _controller_stats(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Mean of numeric controller statistics in the runs' summaries (clipped fraction, energy, ...)."""
    vals: dict[str, list[float]] = {}
    for r in runs:
        summ = r.get("summary", {})
        ctrl = summ.get("controller") if isinstance(summ.get("controller"), dict) else {
            k: v for k, v in summ.items() if any(w in k for w in ("clip", "energy", "stop", "hits"))}
        for k, v in (ctrl or {}).items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                vals.setdefault(k, []).append(float(v))
    return {k: float(np.mean(v)) for k, v in vals.items()}


def _sensitivity(base: Config, plan: Plan, by: dict[str, Any], per_seat: dict[Any, Any],
                 seed0: int) -> dict[str, Any]:
    rows: dict[str, Any] = {}
    ref = {}
    for seat in plan.sensitivity_seats:
        r = per_seat.get((seat, "ideal"), {}).get(seed0)
        if r is not None:
            ref[seat] = r
    for c, r in by.get("sensitivity", []):
        key, seat = c.meta["key"], c.meta["seat"]
        row = rows.setdefault(key, {"key": key, "unit": base.param(key).unit, "base": base.get(key),
                                    "why": base.param(key).why, "runs": []})
        b = ref.get(seat)
        run = {"seat": seat, "value": c.meta["value"],
               "a_rms": _m(r, "a_rms"), "a_w": _m(r, "a_w"),
               "psd_peak_below_4hz": _m(r, "psd_peak_below_4hz"),
               "psd_peak_below_4hz_hz": _m(r, "psd_peak_below_4hz_hz")}
        if b is not None:
            run["a_rms_change_pct"] = 100 * (run["a_rms"] / _m(b, "a_rms") - 1)
            run["a_w_change_pct"] = 100 * (run["a_w"] / _m(b, "a_w") - 1)
        row["runs"].append(run)
    # headline reduction SPS → SAC+NSS at each variation (both seats varied the same way)
    for row in rows.values():
        by_val: dict[str, dict[str, float]] = {}
        for run in row["runs"]:
            by_val.setdefault(repr(run["value"]), {})[run["seat"]] = run["a_rms"]
        red = {}
        for v, d in by_val.items():
            if "passive" in d and "sac+nss" in d:
                red[v] = pct(d["passive"], d["sac+nss"])
            elif "passive" in d and "sac+nss" in ref:
                red[v] = pct(d["passive"], _m(ref["sac+nss"], "a_rms"))
            elif "sac+nss" in d and "passive" in ref:
                red[v] = pct(_m(ref["passive"], "a_rms"), d["sac+nss"])
        row["sacnss_reduction_pct"] = red
        ch = [abs(run.get("a_rms_change_pct", 0.0)) for run in row["runs"]]
        row["max_abs_change_pct"] = max(ch) if ch else 0.0
    skipped = []
    for e in estimate_parameters(base):
        k = e["key"]
        if k in rows:
            continue
        vals, _ = _sens_values(base, k)
        if not vals:
            skipped.append({"key": k, "reason": "no stated range (limits only)"})
            continue
        reasons = {s: _inactive_reason(base.with_overrides({"run.seat": s, "run.model": plan.seat_model}),
                                       k, s) for s in plan.sensitivity_seats}
        if all(reasons.values()):
            skipped.append({"key": k, "reason": "; ".join(sorted(set(reasons.values())))})
        elif plan.sensitivity is not None and k not in plan.sensitivity:
            skipped.append({"key": k, "reason": "not in this plan's sensitivity list"})
    base_red = (pct(_m(ref["passive"], "a_rms"), _m(ref["sac+nss"], "a_rms"))
                if "passive" in ref and "sac+nss" in ref else math.nan)
    ranked = sorted(rows.values(), key=lambda r: -r["max_abs_change_pct"])
    return {"reference": {s: {"a_rms": _m(r, "a_rms"), "a_w": _m(r, "a_w")} for s, r in ref.items()},
            "reference_sacnss_reduction_pct": base_red, "parameters": ranked, "not_varied": skipped}


def _seed_spread(t6: dict[str, Any], t8: dict[str, Any]) -> dict[str, Any]:
    """Coefficient of variation [%] of a_rms and the PSD maximum over terrain seeds, per case."""
    out = {}
    for name, row in [*((f"{m} passive", r) for m, r in t6.items()), *t8.items()]:
        o = row["ours"]
        a, p = o["a_rms"], o.get("psd_peak_below_4hz", o.get("psd_peak"))
        out[name] = {"n": a["n"],
                     "a_rms_cv_pct": 100 * a["std"] / a["mean"] if a["mean"] else math.nan,
                     "psd_below_4hz_cv_pct": 100 * p["std"] / p["mean"] if p["mean"] else math.nan}
    return out


#: model.md §7/§10: the passive seat's k_s, c_s are Table 7 values whose use for the SPS is an estimate; §10
#: lists k_s (to 15 kN/m) as the third calibration knob and §7 offers c_s = 600–800 N s/m as its fallback.
SEAT_FALLBACK: dict[str, tuple[float, float]] = {"seat.k_s": (3000.0, 15000.0), "seat.c_s": (600.0, 800.0)}


def _calibration(cfg: Config) -> dict[str, Any]:
    """Every value that differs from the schema defaults, and whether it is an admissible calibration.

    Admissible (model.md §10): an ``estimate`` inside its config range, or the seat's k_s / c_s inside the
    model.md §7 fallback (:data:`SEAT_FALLBACK`; note that they also apply to the NSS and SAC seats).
    """
    changes = []
    for key, p in cfg.params.items():
        v = cfg.get(key)
        if v == p.default or p.tag == "run":
            continue
        num = isinstance(v, (int, float)) and not isinstance(v, bool)
        inside = p.range is None or not num or p.range[0] <= v <= p.range[1]
        basis = "estimate inside its range" if p.tag == "estimate" and inside else None
        if basis is None and key in SEAT_FALLBACK and num and inside:
            lo, hi = SEAT_FALLBACK[key]
            if lo <= v <= hi:
                basis = "model.md §7 seat fallback (applies to every seat)"
        changes.append({"key": key, "default": p.default, "value": v, "tag": p.tag,
                        "admissible": basis is not None, "basis": basis or "not admissible"})
    return {"performed": bool(changes), "changes": changes,
            "note": "No calibration: every value is the config default" if not changes else
            "Values differ from the defaults (admissible calibration = an 'estimate' inside its range, or "
            "the §7 seat fallback, model.md §7/§10)"}


def _code_version() -> str:
    import compactor_ros

    ver = getattr(compactor_ros, "__version__", "?")
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             timeout=5, cwd=here).stdout.strip()
        if rev:
            dirty = subprocess.run(["git", "status", "--porcelain", "--", str(here.parent),
                                    str(here.parent.parent / "config")], capture_output=True, text=True,
                                   timeout=5, cwd=here).stdout.strip()
            rev += "+uncommitted changes" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"{ver} ({rev})" if rev else ver


def _settings(base: Config, plan: Plan) -> dict[str, Any]:
    fs = 1.0 / float(base.get("run.dt_exchange"))
    seg = float(base.get("comfort.psd_segment_s"))
    dur = float(base.get("run.duration_s"))
    ov = float(base.get("comfort.psd_overlap"))
    nav = int((dur - seg) // (seg * (1 - ov)) + 1) if dur >= seg else 1
    return {
        "duration_s": dur, "warmup_s": float(base.get("run.warmup_s")),
        "dt_exchange_s": float(base.get("run.dt_exchange")), "substeps": base.get("run.substeps"),
        "seed0": int(base.get("run.seed")), "seeds": plan.seeds, "seat_model": plan.seat_model,
        "speed_kmh": base.get("operation.speed_kmh"), "seat_mass_kg": base.get("seat.mass"),
        "controller_law": base.get("controller.law"), "terrain_class": base.get("terrain.iso_class"),
        "psd": {"signal": "raw seat acceleration (unweighted)", "window": "hann", "overlap": ov,
                "df_hz": 1.0 / seg if dur >= seg else 1.0 / dur, "averages": nav, "fs_hz": fs},
        "percent_convention": "(larger - smaller) / larger, the paper's claimed larger value as denominator",
        "a_ws": "a_rms = plain r.m.s. of the seat acceleration (paper eq 23, primary); "
                "a_w = ISO 2631-1 Wk-weighted r.m.s. (both over the recorded interval)",
        "config_digest": base.digest(), "code_version": _code_version(), "config_source": base.source,
    }


# --- report -----------------------------------------------------------------------------------------

def _f(x: Any, nd: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "**no**"
    if isinstance(x, (int, float)):
        if not math.isfinite(x):
            return "—"
        return f"{x:.{nd}f}"
    return str(x)


def _ms(s: dict[str, float], nd: int = 3) -> str:
    """mean ± sd (n)."""
    if s["n"] == 0:
        return "—"
    return f"{s['mean']:.{nd}f}" if s["n"] == 1 else f"{s['mean']:.{nd}f} ± {s['std']:.{nd}f}"


def write_report(out_dir: str | Path, comp: dict[str, Any], cases: Sequence[Case],
                 results: Sequence[dict[str, Any]], figures: bool = True) -> dict[str, str]:
    """Write REPORT.md, reproduction.json, runs.json and PNG figures under ``out_dir``.

    Returns
    -------
    dict
        Paths written, by kind.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create directory ({exc.strerror})") from None
    paths: dict[str, str] = {}
    figs = _figures(out, comp, cases, results) if figures else {}
    paths.update(figs)
    (out / "reproduction.json").write_text(json.dumps(_clean(comp), indent=1, allow_nan=False) + "\n")
    paths["json"] = str(out / "reproduction.json")
    runs = [{"group": c.group, "meta": c.meta, "digest": c.cfg.digest(), "metrics": r["metrics"],
             "wall_s": r.get("wall_s")} for c, r in zip(cases, results, strict=True)]
    (out / "runs.json").write_text(json.dumps(_clean(runs), indent=1, allow_nan=False) + "\n")
    paths["runs"] = str(out / "runs.json")
    (out / "REPORT.md").write_text(_markdown(comp, figs))
    paths["report"] = str(out / "REPORT.md")
    return paths


def _clean(x: Any) -> Any:
    """JSON-safe: NaN/inf → None, tuples → lists."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, np.generic):
        return _clean(x.item())
    return x


def _headlines(c: dict[str, Any]) -> list[str]:
    """A few one-line paper-vs-ours comparisons for the top of the report."""
    out = []
    pairs = c["table6"]["pairs"]
    if "1d>3d" in pairs:
        e = pairs["1d>3d"]
        out.append(f"1-D over 3-D, passive seat: a_ws excess {e['paper_aws_pct']:.1f} % → "
                   f"{_ms(e['aws_pct'], 1)} %; max PSD excess {e['paper_psd_pct']:.1f} % → "
                   f"{_ms(e['psd_pct'], 1)} % (Fig 8c, §4.2).")
    t8 = c["table8"]
    for key in ("sac/ideal", "nss/ideal", "sac+nss/ideal", "sac+nss/semi-active"):
        red = t8.get(key, {}).get("reduction_vs_sps")
        if red:
            out.append(f"{SEAT_LABEL[t8[key]['seat']]} ({t8[key]['actuator']}) vs SPS, a_ws reduction "
                       f"{_f(red['paper_aws_pct'], 1)} % → {_ms(red['aws_pct'], 1)} %; PSD < 4 Hz reduction "
                       f"{_f(red['paper_psd_pct'], 1)} % → {_ms(red['psd_pct'], 1)} % (Fig 11b, Table 8).")
    if "passive/ideal" in t8:
        o = t8["passive/ideal"]["ours"]
        t6 = paper.TABLE6["3d"]
        out.append(f"3-D SPS max PSD < 4 Hz: {paper.TABLE8_PSD_BELOW_4HZ['passive'].value} (Table 8) / "
                   f"{t6['psd_peak'].value} (Table 6) m² s⁻³ → {_ms(o['psd_peak_below_4hz'])} at "
                   f"{_ms(o['psd_peak_below_4hz_hz'], 2)} Hz (paper {t6['psd_peak_hz'].value} Hz).")
    e = c.get("experiment")
    if e:
        out.append(f"NSS seat a_ws: measured {e['measured']}, paper's simulation {e['paper_simulated']} → "
                   f"ours {_ms(e['ours_a_rms'], 4)} m/s² ({e['ours_vs_measured_pct']:.1f} % from the "
                   f"measurement; the paper's: {e['paper_difference_pct']:.1f} %).")
    n_ok = sum(1 for o in c["orderings"].values() if o["holds"])
    out.append(f"Orderings and trends the paper claims that hold here: {n_ok} of {len(c['orderings'])}.")
    return out


def _mean(d: dict[str, Any] | None, *path: str) -> float | None:
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    if isinstance(d, dict):
        return d.get("mean")
    return d


def side_by_side(a: dict[str, Any], b: dict[str, Any], labels: tuple[str, str] = ("base", "calibrated")
                 ) -> dict[str, Any]:
    """Key numbers of two reproductions (two parameter sets) beside the paper's.

    Parameters
    ----------
    a, b
        Two :func:`analyse` results (e.g. the default and the calibrated configuration).
    labels
        Column names of ``a`` and ``b``.

    Returns
    -------
    dict
        ``labels``, ``sources`` (config files), ``rows`` (item, unit, paper, one value per label; means over
        seeds, every number taken from the two results), ``orderings`` (claim → holds per label),
        ``held`` (label → count) and ``changes`` (``b``'s calibration changes).
    """
    rows: list[dict[str, Any]] = []

    def row(item: str, unit: str, ref: float | None, *path: str) -> None:
        va, vb = _mean(a, *path), _mean(b, *path)
        if (va is None and vb is None) or any(r["item"] == item for r in rows):
            return  # absent, or already listed (the 3-D SPS is both Table 6's and Table 8's case)
        rows.append({"item": item, "unit": unit, "paper": ref, labels[0]: va, labels[1]: vb})

    for m in ("1d", "2d", "3d"):
        if m not in a.get("table6", {}).get("models", {}):
            continue
        ml = MODEL_LABEL[m]
        ref6 = paper.TABLE6.get(m, {})
        row(f"{ml} SPS: PSD peak frequency", "Hz", ref6["psd_peak_hz"].value if ref6 else None,
            "table6", "models", m, "ours", "psd_peak_hz")
        row(f"{ml} SPS: max PSD", "m² s⁻³", ref6["psd_peak"].value if ref6 else None,
            "table6", "models", m, "ours", "psd_peak")
        row(f"{ml} SPS: a_rms (eq 23)", "m/s²", paper.implied_aws()["models"].get(m),
            "table6", "models", m, "ours", "a_rms")
        row(f"{ml} SPS: a_w (Wk)", "m/s²", None, "table6", "models", m, "ours", "a_w")
    for pk, e in a.get("table6", {}).get("pairs", {}).items():
        x, y = pk.split(">")
        row(f"{MODEL_LABEL[x]} over {MODEL_LABEL[y]}: a_ws excess", "%", e["paper_aws_pct"],
            "table6", "pairs", pk, "aws_pct")
        row(f"{MODEL_LABEL[x]} over {MODEL_LABEL[y]}: max-PSD excess", "%", e["paper_psd_pct"],
            "table6", "pairs", pk, "psd_pct")
    for key, r8 in a.get("table8", {}).items():
        seat, act = r8["seat"], r8["actuator"]
        name = f"3-D {SEAT_LABEL.get(seat, seat)}{' (semi-active)' if act != 'ideal' else ''}"
        ideal = act == "ideal"
        row(f"{name}: max PSD < 4 Hz", "m² s⁻³",
            paper.TABLE8_PSD_BELOW_4HZ[seat].value if ideal and seat in paper.TABLE8_PSD_BELOW_4HZ else None,
            "table8", key, "ours", "psd_peak_below_4hz")
        row(f"{name}: a_rms (eq 23)", "m/s²", paper.implied_aws()["seats"].get(seat) if ideal else None,
            "table8", key, "ours", "a_rms")
        row(f"{name}: a_w (Wk)", "m/s²", None, "table8", key, "ours", "a_w")
        if seat != "passive":
            red = r8.get("reduction_vs_sps") or {}
            row(f"{name}: a_ws reduction vs SPS", "%", red.get("paper_aws_pct"),
                "table8", key, "reduction_vs_sps", "aws_pct")
            row(f"{name}: PSD < 4 Hz reduction vs SPS", "%", red.get("paper_psd_pct"),
                "table8", key, "reduction_vs_sps", "psd_pct")
    if a.get("experiment"):
        row("NSS seat a_rms vs the measurement (0.2385)", "m/s²", a["experiment"]["measured"],
            "experiment", "ours_a_rms")
    orderings = {cid: {"claim": o["claim"], labels[0]: o["holds"],
                       labels[1]: b.get("orderings", {}).get(cid, {}).get("holds")}
                 for cid, o in a.get("orderings", {}).items()}
    held = {lab: sum(1 for o in orderings.values() if o[lab] is True) for lab in labels}
    return {"labels": list(labels), "rows": rows, "orderings": orderings, "held": held,
            "n_orderings": len(orderings), "changes": b.get("calibration", {}).get("changes", []),
            "sources": {labels[0]: a.get("settings", {}).get("config_source"),
                        labels[1]: b.get("settings", {}).get("config_source")}}


def _markdown_side_by_side(s: dict[str, Any], w: Any) -> None:
    la, lb = s["labels"]
    w(f"\n## Parameter sets side by side: {la} and {lb}\n")
    w(f"Both columns come from complete runs of the same plan: `{la}` = {s['sources'].get(la)}, `{lb}` = "
      f"{s['sources'].get(lb)} (its own full report: `{lb}/REPORT.md`). The {lb} set changes:\n")
    for ch in s["changes"]:
        w(f"- `{ch['key']}` {ch['default']} → {ch['value']} ({ch['tag']}; admissible: "
          f"{_f(ch['admissible'])}, {ch.get('basis', '')})")
    w(f"\n| item | unit | paper | {la} | {lb} |\n|---|---|---|---|---|")
    for r in s["rows"]:
        nd = 4 if r["unit"] == "m/s²" else 3
        w(f"| {r['item']} | {r['unit']} | {_f(r['paper'], nd)} | {_f(r[la], nd)} | {_f(r[lb], nd)} |")
    w(f"\n| paper's claim | holds: {la} | holds: {lb} |\n|---|---|---|")
    for o in s["orderings"].values():
        w(f"| {o['claim']} | {_f(o[la])} | {_f(o[lb])} |")
    w(f"\nOrderings holding: {la} {s['held'][la]}/{s['n_orderings']}, {lb} {s['held'][lb]}/"
      f"{s['n_orderings']}. Means over the terrain seeds; the paper's a_ws are the implied values "
      "(model.md §11).\n")


def _markdown(c: dict[str, Any], figs: dict[str, str]) -> str:
    st = c["settings"]
    L: list[str] = []
    w = L.append
    w("# Reproduction of Jiang et al. (IJAV 2023) with compactor_ros\n")
    w(f"Code {st['code_version']}, config digest `{st['config_digest'][:16]}`. Runs: {st['duration_s']:g} s "
      f"recorded after {st['warmup_s']:g} s warm-up, exchange {st['dt_exchange_s'] * 1e3:g} ms × "
      f"{st['substeps']} substeps, {st['speed_kmh']:g} km/h, {st['seat_mass_kg']:g} kg, ISO 8608 class "
      f"{st['terrain_class']}, controller {st['controller_law']}; terrain seeds {st['seed0']}…"
      f"{st['seed0'] + st['seeds'] - 1} for Tables 6/8 (mean ± sample s.d. over seeds), seed {st['seed0']} "
      "for Fig 12 and the sensitivity study.\n")
    p = st["psd"]
    w(f"- **a_ws**: {st['a_ws']}.\n- **PSD**: {p['signal']}, Welch, {p['window']} window, "
      f"{100 * p['overlap']:g} % overlap, Δf = {p['df_hz']:g} Hz, {p['averages']} averages, fs = "
      f"{p['fs_hz']:g} Hz; peak frequencies are ±Δf/2.\n- **Percentages**: {st['percent_convention']} "
      "(a reversed ordering shows as a negative number).\n- **Nothing from the paper is fed into the "
      "model**; the paper's numbers are printed for comparison only (`compactor_ros/study/paper.py`). "
      f"{c['calibration']['note']}.\n")
    if "wall_s" in c:
        w(f"- **Run time**: {c['n_runs']} runs ({c['n_unique']} distinct) in {c['wall_s']:.1f} s wall with "
          f"{c['workers']} worker(s); simulated {c['sim_seconds']:.0f} s → "
          f"{c['sim_seconds'] / max(c['wall_s'], 1e-9):.0f}× real time overall.\n")
    if c["calibration"]["changes"]:
        w("\n| changed key | default | value | tag | admissible calibration |\n|---|---|---|---|---|")
        for ch in c["calibration"]["changes"]:
            w(f"| `{ch['key']}` | {ch['default']} | {ch['value']} | {ch['tag']} | {_f(ch['admissible'])} "
              f"({ch.get('basis', '')}) |")
        w("")

    w("\n## Headline numbers (paper → ours, a_ws = plain r.m.s., eq 23)\n")
    for line in _headlines(c):
        w(f"- {line}")
    if c.get("side_by_side"):
        _markdown_side_by_side(c["side_by_side"], w)
    w("\n## Orderings the paper claims\n\n| claim | source | holds here | detail |\n|---|---|---|---|")
    for o in c["orderings"].values():
        det = o.get("seeds_holding") or o.get("points_holding") or ""
        if "seeds_holding" in o:
            det = f"{det} seeds"
        if "holds_a_w" in o:
            det += f"; with a_w: {_f(o['holds_a_w'])}"
        if "holds_semi_active" in o:
            det += f"; semi-active SAC: {_f(o['holds_semi_active'])}"
        if "per_seat" in o:
            det = ", ".join(f"{SEAT_LABEL.get(k, k)} {_f(v['holds'])}"
                            + ("" if v["monotonic"] or not v["holds"] else " (not monotonic)")
                            for k, v in o["per_seat"].items())
        if "range_a_rms" in o:
            det = ", ".join(f"{SEAT_LABEL.get(k, k)} {v:.3f}" for k, v in o["range_a_rms"].items()) + " m/s²"
        w(f"| {o['claim']} | {o['source']} | {_f(o['holds'])} | {det} |")

    t6 = c["table6"]
    w("\n## Table 6 and Fig 8c: passive seat on the 1-D, 2-D and 3-D models\n")
    w("| model | PSD peak f (Hz): paper / ours | max PSD (m² s⁻³): paper / ours | a_rms (eq 23) ours | "
      "implied paper a_ws | a_w (Wk) ours | max PSD < 4 Hz ours |\n|---|---|---|---|---|---|---|")
    for m, row in t6["models"].items():
        o, cm = row["ours"], row.get("compare", {})
        w(f"| {MODEL_LABEL.get(m, m)} | {_f(cm.get('psd_peak_hz', {}).get('paper'))} / "
          f"{_ms(o['psd_peak_hz'])} | {_f(cm.get('psd_peak', {}).get('paper'))} / {_ms(o['psd_peak'])} | "
          f"{_ms(o['a_rms'])} | {_f(cm.get('a_rms_vs_implied', {}).get('paper'))} | {_ms(o['a_w'])} | "
          f"{_ms(o['psd_peak_below_4hz'])} |")
    if t6["pairs"]:
        w("\n| pair | a_ws excess: paper (Fig 8c) | ours a_rms | ours a_w | PSD excess: paper (§4.2) | ours "
          "|\n|---|---|---|---|---|---|")
        for k, e in t6["pairs"].items():
            a, b = k.split(">")
            w(f"| {MODEL_LABEL[a]} > {MODEL_LABEL[b]} | {e['paper_aws_pct']:.1f} % | "
              f"{_ms(e['aws_pct'], 1)} % | {_ms(e['a_w_pct'], 1)} % | {e['paper_psd_pct']:.1f} % | "
              f"{_ms(e['psd_pct'], 1)} % |")
    w("\nThe 'implied' a_ws are derived from the paper's percentages and its 0.2157 m/s² NSS simulation "
      "(model.md §11); the paper prints no absolute a_ws for these cases.")
    for k in ("fig8c", "fig8d"):
        if k in figs:
            w(f"\n![{k}]({Path(figs[k]).name})")

    w("\n## Table 8 and Fig 11b: 3-D model, four seats; ideal and semi-active actuator\n")
    w("| seat | actuator | max PSD < 4 Hz (m² s⁻³): paper / ours | at f (Hz) | a_rms ours | implied paper "
      "a_ws | a_w ours | a_ws reduction vs SPS: paper / ours (a_rms; a_w) | PSD reduction: paper / ours | "
      "controller |\n|---|---|---|---|---|---|---|---|---|---|")
    for row in c["table8"].values():
        o, cm, red = row["ours"], row.get("compare", {}), row.get("reduction_vs_sps")
        redtxt = (f"{_f(red['paper_aws_pct'], 1)} / {_ms(red['aws_pct'], 1)}; {_ms(red['a_w_pct'], 1)} %"
                  if red else "—")
        psdred = f"{_f(red['paper_psd_pct'], 1)} / {_ms(red['psd_pct'], 1)} %" if red else "—"
        ctl = ", ".join(f"{k} {v:.3g}" for k, v in row["controller"].items()) or "—"
        w(f"| {SEAT_LABEL.get(row['seat'], row['seat'])} | {row['actuator']} | "
          f"{_f(cm.get('psd_peak_below_4hz', {}).get('paper'))} / {_ms(o['psd_peak_below_4hz'])} | "
          f"{_ms(o['psd_peak_below_4hz_hz'], 2)} | {_ms(o['a_rms'])} | "
          f"{_f(cm.get('a_rms_vs_implied', {}).get('paper'))} | {_ms(o['a_w'])} | {redtxt} | {psdred} | "
          f"{ctl} |")
    w("\nNote: Table 8's SPS value (0.621) exceeds Table 6's 3-D value (0.480) although Table 6's peak lies "
      "below 4 Hz: the paper's two tables come from different runs or settings (model.md §11). Compare "
      "trends and ratios rather than absolute values. 'semi-active' replaces c_s and the ideal actuator "
      "by one dissipative damper (model.md §8; the paper's controller is the ideal one).")
    for k in ("fig11b", "fig11c"):
        if k in figs:
            w(f"\n![{k}]({Path(figs[k]).name})")

    e = c.get("experiment")
    if e:
        w("\n## Experiment check (§4.3, Fig 10): NSS seat\n")
        w("| | a_ws (m/s²) | difference to the measurement |\n|---|---|---|")
        w(f"| measured (paper) | {e['measured']:.4f} | — |")
        w(f"| simulated (paper) | {e['paper_simulated']:.4f} | {e['paper_difference_pct']:.1f} % printed, "
          f"{e['paper_difference_pct_recomputed']:.1f} % recomputed |")
        w(f"| ours, a_rms (eq 23) | {_ms(e['ours_a_rms'], 4)} | {e['ours_vs_measured_pct']:.1f} % |")
        w(f"| ours, a_w (Wk) | {_ms(e['ours_a_w'], 4)} | — |")
        w(f"\nOurs vs the paper's simulation: {e['ours_vs_paper_sim_pct']:.1f} %. Percentages follow the "
          "paper's convention, (larger − smaller)/larger.")

    w("\n## Fig 12: a_ws vs driver mass and vs speed (3-D, ideal actuator)\n")
    for g, title, unit in (("fig12a", "driver mass", "kg"), ("fig12b", "speed", "km/h")):
        f12 = c["fig12"].get(g)
        if not f12 or not f12["curves"]:
            continue
        seats = list(f12["curves"])
        xs = f12["curves"][seats[0]]["x"]
        w(f"\n**{title} ({unit})**, a_rms (eq 23) in m/s² [a_w in brackets]\n")
        w("| " + title + " | " + " | ".join(SEAT_LABEL.get(s, s) for s in seats) + " |")
        w("|---" * (len(seats) + 1) + "|")
        for i, x in enumerate(xs):
            w(f"| {x:g} | " + " | ".join(f"{f12['curves'][s]['a_rms'][i]:.3f} "
                                         f"[{f12['curves'][s]['a_w'][i]:.3f}]" for s in seats) + " |")
        w("\n| seat | LS slope of a_rms | range (m/s²) | range (% of mean) |\n|---|---|---|---|")
        for s in seats:
            t = f12["curves"][s]["trend_a_rms"]
            if t:
                w(f"| {SEAT_LABEL.get(s, s)} | {t['slope']:.4g} m/s² per {unit} | {t['range']:.3f} | "
                  f"{t['rel_range_pct']:.1f} |")
        if g in figs:
            w(f"\n![{g}]({Path(figs[g]).name})")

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
          + f"; SAC+NSS reduction {_f(sens['reference_sacnss_reduction_pct'], 1)} % (paper "
          f"{paper.FIG11B_AWS_RED_PCT['sac+nss'].value} %). Sorted by the largest |change|.\n")
        w("| key | base | value | seat | a_rms (m/s²) | change | a_w change | PSD peak < 4 Hz at (Hz) | "
          "SAC+NSS reduction |\n|---|---|---|---|---|---|---|---|---|")
        for row in sens["parameters"]:
            for run in row["runs"]:
                red = row["sacnss_reduction_pct"].get(repr(run["value"]))
                w(f"| `{row['key']}` | {row['base']} | {run['value']} | {SEAT_LABEL.get(run['seat'])} | "
                  f"{run['a_rms']:.4f} | {_f(run.get('a_rms_change_pct'), 1)} % | "
                  f"{_f(run.get('a_w_change_pct'), 1)} % | {_f(run['psd_peak_below_4hz_hz'], 2)} | "
                  f"{_f(red, 1)} % |")
    if sens["not_varied"]:
        w("\nNot varied: " + "; ".join(f"`{x['key']}` ({x['reason']})" for x in sens["not_varied"]) + ".")
    if "sensitivity" in figs:
        w(f"\n![sensitivity]({Path(figs['sensitivity']).name})")

    w("\n## Terrain-seed spread\n\nThe paper shows one terrain realisation. Coefficient of variation over "
      f"{st['seeds']} seeds:\n\n| case | n | a_rms CV | max-PSD CV |\n|---|---|---|---|")
    for name, v in c["seed_spread"].items():
        w(f"| {name} | {v['n']} | {_f(v['a_rms_cv_pct'], 1)} % | {_f(v['psd_below_4hz_cv_pct'], 1)} % |")
    w("\nA difference between two cases smaller than about twice these spreads is not resolved by one "
      "realisation.\n")
    return "\n".join(L) + "\n"


# --- figures ----------------------------------------------------------------------------------------

def _figures(out: Path, comp: dict[str, Any], cases: Sequence[Case], results: Sequence[dict[str, Any]]
             ) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, str] = {}

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        figs[name] = str(path)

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
        # the ISO engineer's generic PSD overlay (compactor_ros/plots.py), log y
        from compactor_ros.plots import psd_overlay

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
        fig = plot_metric_lines({SEAT_LABEL.get(s, s): cv for s, cv in f12["curves"].items()}, xl,
                                f"{'Fig 12a' if g == 'fig12a' else 'Fig 12b'}: 3-D model")
        save(fig, g)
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


def plot_metric_lines(curves: dict[str, dict[str, Any]], xlabel: str, title: str,
                      metrics: Sequence[tuple[str, str]] = (("a_w", "a_w, Wk-weighted (m/s²)"),
                                                            ("a_rms", "a_rms, eq 23 (m/s²)"))) -> Any:
    """Side-by-side panels of metric vs parameter, one line per curve, optional seed error bars.

    ``curves[label]`` holds ``x`` and, per metric, a list of means; ``<metric>_std`` (optional) gives
    error bars over seeds (as in the paper's Fig 12, which shows one realisation).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 3.6), squeeze=False)
    for ax, (k, ylabel) in zip(axes[0], metrics, strict=True):
        for lab, cv in curves.items():
            err = cv.get(f"{k}_std")
            ax.errorbar(cv["x"], cv[k], yerr=err, marker="o", ms=3, capsize=2 if err else 0, label=lab)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return fig


# --- driver -----------------------------------------------------------------------------------------

def reproduce(
    cfg: Config | None = None,
    plan: Plan | None = None,
    *,
    out: str | Path | None = "reproduction",
    workers: int = 1,
    dask: str | Any | None = None,
    progress: bool = False,
    figures: bool = True,
    compare_with: dict[str, Any] | None = None,
    labels: tuple[str, str] = ("base", "calibrated"),
) -> dict[str, Any]:
    """Run the whole reproduction and write the report.

    Parameters
    ----------
    cfg
        Base configuration (defaults if omitted).
    plan
        Case list settings; :class:`Plan` defaults if omitted, :meth:`Plan.quick` for ``--quick``.
    out
        Output directory for REPORT.md, reproduction.json, runs.json and figures; ``None`` writes nothing.
    workers, dask, progress
        As for :func:`compactor_ros.study.runner.run_tasks`.
    figures
        Write PNG figures.
    compare_with
        A finished reproduction of another parameter set (e.g. ``config/calibrated.yaml``): the report gets
        a side-by-side section (:func:`side_by_side`) with ``labels`` (this run, the other).

    Returns
    -------
    dict
        The comparison (the content of reproduction.json), with ``paths`` of the files written.
    """
    cfg = cfg if cfg is not None else load_config()
    plan = plan if plan is not None else Plan()
    cases = build_cases(cfg, plan)
    t0 = time.perf_counter()
    bar = Progress(len({c.cfg.digest() for c in cases}), "reproduce", enabled=progress)
    results = run_configs([c.cfg for c in cases], workers=workers, dask=dask, progress=bar,
                          psd_fmax=[PSD_FMAX if c.psd else 0.0 for c in cases])
    wall = time.perf_counter() - t0
    comp = analyse(cfg, plan, cases, results)
    uniq = {c.cfg.digest(): c for c in cases}
    comp.update({
        "wall_s": wall, "n_runs": len(cases), "n_unique": len(uniq), "workers": workers if dask is None
        else f"dask {dask if isinstance(dask, str) else 'cluster'}",
        "sim_seconds": float(sum(float(c.cfg.get("run.duration_s")) + float(c.cfg.get("run.warmup_s"))
                                 for c in uniq.values())),
    })
    if compare_with is not None:
        comp["side_by_side"] = side_by_side(comp, compare_with, labels)
    if out is not None:
        comp["paths"] = write_report(out, comp, cases, results, figures=figures)
    return comp


def with_plan_overrides(plan: Plan, **kw: Any) -> Plan:
    """A copy of ``plan`` with the given fields replaced (ignores ``None`` values)."""
    return replace(plan, **{k: v for k, v in kw.items() if v is not None})

"""Diagnosis and admissible calibration of the estimated parameters (model.md §7, §10, §11; issue 6).

Two parts:

* **Diagnosis** — why the 2-D/3-D passive seat is rough and peaks near 1.5 Hz: the linear modes of the
  assembled model (:func:`modal_table`: frequency, damping ratio, the DOFs that carry the kinetic energy, the
  seat's share), and a set of diagnostic runs (:func:`diagnose`) that vary one suspect at a time (terrain
  class and envelopment, seat damping, end-stops) and report the seat and cab-floor r.m.s., the PSD peaks,
  the end-stop statistics and the part of the seat response a *linear* seat would give for the simulated
  floor motion (the 1-DOF base-excitation transmissibility, a textbook result) — the excess is what the
  end-stop impacts add.
* **Calibration** (:func:`calibrate`) — moves only ``estimate`` values inside their config ranges, in the
  order of model.md §10: I_cy (``vehicle.inertia.cab_pitch``), then Bekker n (``soil.wheel.n``), then the
  passive-seat k_s, and finally the §7 seat fallback (k_s ≈ 15 kN/m with c_s = 600–800 N s/m; c_s is tagged
  ``paper`` in config but §7 offers it as the fallback and its config range reaches 800). The target is the
  paper's PSD peak *frequency* of the passive seat on the 2-D and 3-D models (Table 6: 1.899 Hz), never an
  amplitude; a stage stops the search when the peak sits within half a PSD bin of the target.

Numbers come from runs of :func:`compactor_ros.study.runner.run_tasks`; the paper's values are read from
:mod:`compactor_ros.study.paper` and used as the target frequency only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from compactor_ros.config import Config, load_config
from compactor_ros.errors import ConfigError
from compactor_ros.study import paper
from compactor_ros.study.runner import SimTask, run_tasks

__all__ = [
    "FALLBACK",
    "ORDER",
    "Stage",
    "calibrate",
    "calibrated_yaml",
    "diagnose",
    "modal_table",
    "run_diag",
    "transmissibility",
]

#: Calibration knobs in the order of model.md §10 (key, grid points over its config range).
ORDER: tuple[tuple[str, tuple[float, ...]], ...] = (
    ("vehicle.inertia.cab_pitch", (400.0, 450.0, 500.0, 550.0, 600.0, 650.0, 700.0)),
    ("soil.wheel.n", (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1)),
    ("seat.k_s", (5800.0, 8000.0, 10000.0, 12500.0, 15000.0)),
)
#: model.md §7 seat fallback: k_s ≈ 15 kN/m with c_s = 600–800 N s/m.
FALLBACK: tuple[tuple[float, float], ...] = ((15000.0, 600.0), (15000.0, 700.0), (15000.0, 800.0))


def modal_table(cfg: Config, model: str | None = None, n: int = 8) -> list[dict[str, Any]]:
    """Linear modes of the assembled vehicle + passive seat about static equilibrium (model.md §11).

    Parameters
    ----------
    cfg
        Configuration.
    model : {'1d', '2d', '3d'}, optional
        Vehicle model (default ``run.model``).
    n
        Number of modes returned (lowest first).

    Returns
    -------
    list of dict
        Per mode: ``f_hz`` (undamped [Hz]), ``zeta`` (modal damping ratio of the linear C, from the
        state-space eigenvalues [-]), ``dominant`` (DOF → share of the modal kinetic energy, shares ≥ 5 %),
        ``seat_share`` (the seat DOF's share [-]) and ``seat_over_floor`` (|z_s/z_cs| in the mode shape [-]).
    """
    from scipy.linalg import eig

    from compactor_ros.model.geometry import build_vehicle, eigenfrequencies, linear_matrices, static_solve

    vm = static_solve(build_vehicle(cfg, model=model))
    dofs, M, K, C = linear_matrices(vm, damping=True)
    f, phi = eigenfrequencies(M, K)
    # damped modes: state-space eigenvalues s = −ζω ± jω√(1−ζ²); match each to the nearest undamped mode
    nd = len(dofs)
    A = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = eig(A, right=False)
    lam = lam[np.imag(lam) > 1e-9]
    wn = np.abs(lam)
    zeta = -np.real(lam) / np.maximum(wn, 1e-12)
    s = dofs.index("z_s")
    out = []
    for i in range(min(n, nd)):
        v = phi[:, i]
        ke = v * (M @ v)  # modal kinetic-energy split (sums to 1 for M-normalised shapes)
        ke = ke / ke.sum()
        j = int(np.argmin(np.abs(wn / (2 * np.pi) - f[i])))
        floor = float(vm.seat_base_row @ v)
        out.append({
            "f_hz": float(f[i]), "zeta": float(zeta[j]) if lam.size else math.nan,
            "dominant": {d: round(float(e), 3) for d, e in zip(dofs, ke, strict=True) if e >= 0.05},
            "seat_share": float(ke[s]),
            "seat_over_floor": float(abs(v[s]) / abs(floor)) if abs(floor) > 1e-12 else math.inf,
        })
    return out


def transmissibility(f: np.ndarray, fn: float, zeta: float) -> np.ndarray:
    """1-DOF base-excitation acceleration transmissibility |z̈_s/z̈_cs| (textbook, e.g. Rao §3.6).

    Parameters
    ----------
    f
        Frequencies [Hz].
    fn
        Seat natural frequency √(k_s/m_s)/2π [Hz].
    zeta
        Seat damping ratio c_s/(2√(k_s m_s)) [-].

    Returns
    -------
    ndarray
        |(1 + 2jζr)/(1 − r² + 2jζr)|, r = f/fn [-].
    """
    r = np.asarray(f, dtype=float) / fn
    return np.abs((1 + 2j * zeta * r) / (1 - r**2 + 2j * zeta * r))


def run_diag(task: SimTask) -> dict[str, Any]:
    """Worker: simulate one configuration; seat metrics, seat and floor PSDs, the linear-seat prediction.

    Returns
    -------
    dict
        ``a_rms``, ``a_w``, ``floor_a_rms`` [m/s²], ``psd_peak_hz``, ``floor_psd_peak_hz`` [Hz], ``psd_peak``
        [m² s⁻³], ``linear_a_rms`` (√∫ G_floor |T|² df for the seat's own k_s, c_s, m_s [m/s²]),
        ``plant`` (end-stop and contact statistics) and the PSDs (``f``, ``G_seat``, ``G_floor``) to 10 Hz.
    """
    from compactor_ros.comfort.psd import welch_psd
    from compactor_ros.sim import simulate

    cfg = load_config(None, overrides=task.values)
    res = simulate(cfg)
    fs = 1.0 / float(cfg.get("run.dt_exchange"))
    seg, ov = float(cfg.get("comfort.psd_segment_s")), float(cfg.get("comfort.psd_overlap"))
    ps = welch_psd(res.seat_acc, fs, segment_s=seg, overlap=ov)
    pf = welch_psd(res.floor_acc, fs, segment_s=seg, overlap=ov)
    f, gs, gf = np.asarray(ps.f), np.asarray(ps.G), np.asarray(pf.G)
    m_s, k_s, c_s = (float(cfg.get(k)) for k in ("seat.mass", "seat.k_s", "seat.c_s"))
    fn = math.sqrt(k_s / m_s) / (2 * math.pi)
    z = c_s / (2 * math.sqrt(k_s * m_s))
    df = float(f[1] - f[0])
    lin = math.sqrt(float(np.sum(gf * transmissibility(f, fn, z) ** 2)) * df)
    c = res.comfort()
    d = c.to_dict()
    keep = f <= 10.0
    lo = (f > 0.2) & keep
    return {
        "a_rms": float(d["a_rms"]), "a_w": float(d["a_w"]), "floor_a_rms": float(np.sqrt(np.mean(
            res.floor_acc ** 2))), "psd_peak_hz": float(d["psd_peak_hz"]), "psd_peak": float(d["psd_peak"]),
        "floor_psd_peak_hz": float(f[lo][np.argmax(gf[lo])]), "linear_a_rms": lin,
        "seat_fn_hz": fn, "seat_zeta": z, "plant": dict(res.plant_stats),
        "f": f[keep].tolist(), "G_seat": gs[keep].tolist(), "G_floor": gf[keep].tolist(),
    }


def _run(configs: Sequence[Config], workers: int) -> list[dict[str, Any]]:
    return run_tasks(run_diag, [SimTask.from_config(c) for c in configs], workers=workers)


#: Diagnostic variants: label → overrides over the base (one suspect at a time).
DIAG_VARIANTS: dict[str, dict[str, Any]] = {
    "base": {},
    "terrain class C (half the class-D amplitude; 'paper' tag, diagnosis only)": {"terrain.iso_class": "C"},
    "no envelopment (envelope_length 0)": {"terrain.envelope_length": 0.0},
    "envelope_length 0.4 m (range end)": {"terrain.envelope_length": 0.4},
    "softer, wider end-stops (0.08 m, 5e4 N/m; range ends)": {"seat.end_stop.clearance": 0.08,
                                                              "seat.end_stop.k": 5.0e4},
    "seat damping c_s 400 (zeta 0.28)": {"seat.c_s": 400.0},
    "I_cy 700": {"vehicle.inertia.cab_pitch": 700.0},
    "Bekker n 1.1": {"soil.wheel.n": 1.1},
    "seat k_s 15 kN/m, c_s 700 (model.md §7 fallback)": {"seat.k_s": 15000.0, "seat.c_s": 700.0},
}


def diagnose(cfg: Config, models: Sequence[str] = ("1d", "2d", "3d"), workers: int = 1,
             variants: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """Modal tables and one-suspect-at-a-time runs of the passive seat.

    Parameters
    ----------
    cfg
        Base configuration (its run length and seed are used).
    models
        Vehicle models.
    workers
        Local worker processes.
    variants
        Label → overrides (default :data:`DIAG_VARIANTS`; the 1-D model skips its pitch/wheel knobs).

    Returns
    -------
    dict
        ``modes`` (model → :func:`modal_table`) and ``runs`` (list of {model, variant, overrides, result}).
    """
    variants = DIAG_VARIANTS if variants is None else variants
    base = cfg.with_overrides({"run.seat": "passive"})
    modes = {m: modal_table(base, m) for m in models}
    jobs: list[tuple[str, str, dict[str, Any]]] = []
    for m in models:
        for label, ov in variants.items():
            if m == "1d" and any(k.startswith(("vehicle.inertia", "soil.wheel")) for k in ov):
                continue
            jobs.append((m, label, ov))
    res = _run([base.with_overrides({**ov, "run.model": m}) for m, _, ov in jobs], workers)
    runs = [{"model": m, "variant": label, "overrides": ov,
             "result": {k: v for k, v in r.items() if k not in ("f", "G_seat", "G_floor")}}
            for (m, label, ov), r in zip(jobs, res, strict=True)]
    return {"modes": modes, "runs": runs}


@dataclass
class Stage:
    """One calibration stage: the knob(s) tried, every candidate's peak frequencies, the choice."""

    name: str
    candidates: list[dict[str, Any]]
    chosen: dict[str, Any]
    reached: bool


def _peak(results: Sequence[dict[str, Any]]) -> float:
    """Peak frequency [Hz] of the seed-averaged raw seat PSD (0.2–10 Hz)."""
    f = np.asarray(results[0]["f"])
    g = np.mean([np.asarray(r["G_seat"]) for r in results], axis=0)
    sel = f > 0.2
    return float(f[sel][np.argmax(g[sel])])


def calibrate(cfg: Config, *, seeds: int = 2, workers: int = 1, models: Sequence[str] = ("2d", "3d"),
              target_hz: float | None = None, tol_hz: float | None = None) -> dict[str, Any]:
    """Move the §10 knobs in order until the passive seat's PSD peak sits at the paper's frequency.

    Parameters
    ----------
    cfg
        Base configuration (run length, seed; its current knob values are the starting point).
    seeds
        Terrain seeds averaged in each candidate's PSD.
    workers
        Local worker processes.
    models
        Models whose peak frequencies are matched (Table 6: 2-D and 3-D at 1.899 Hz).
    target_hz
        Target peak frequency [Hz] (default: Table 6's 2-D/3-D value, a comparison target, never a model
        input).
    tol_hz
        Acceptance: |f_peak − target| ≤ tol for every model (default Δf/2 of the PSD).

    Returns
    -------
    dict
        ``stages`` (per §10 knob and the §7 fallback: candidates with their peak frequency per model and the
        objective max |f − target|), ``values`` (key → {from, to}), ``reached`` and the 1-D peak of the
        final set (reported, not matched: its knob k_s is shared).

    Notes
    -----
    Each stage tries its knob's grid with the earlier knobs at their chosen values and keeps the value with
    the smallest objective (ties: the smaller move from the default). A stage that reaches the tolerance ends
    the search; later knobs stay at their defaults (model.md §10: the earlier knobs are preferred).
    """
    target = float(target_hz if target_hz is not None else paper.TABLE6["3d"]["psd_peak_hz"].value)
    tol = float(tol_hz if tol_hz is not None else 0.5 / float(cfg.get("comfort.psd_segment_s")))
    base = cfg.with_overrides({"run.seat": "passive"})
    seed0 = int(base.get("run.seed"))
    for key, grid in ORDER:
        p = base.param(key)
        if p.range is None or not all(p.range[0] <= v <= p.range[1] for v in grid):
            raise ConfigError(f"{key}: calibration grid outside the config range {p.range}")
    chosen: dict[str, Any] = {}
    stages: list[Stage] = []

    def evaluate(cands: list[dict[str, Any]]) -> list[dict[str, Any]]:
        cfgs, idx = [], []
        for i, ov in enumerate(cands):
            for m in models:
                for s in range(seeds):
                    cfgs.append(base.with_overrides({**chosen, **ov, "run.model": m, "run.seed": seed0 + s}))
                    idx.append((i, m))
        res = _run(cfgs, workers)
        out = []
        for i, ov in enumerate(cands):
            peaks = {m: _peak([r for r, (j, mm) in zip(res, idx, strict=True) if j == i and mm == m])
                     for m in models}
            a = {m: float(np.mean([r["a_rms"] for r, (j, mm) in zip(res, idx, strict=True)
                                   if j == i and mm == m])) for m in models}
            out.append({"set": ov, "peak_hz": peaks, "a_rms": a,
                        "objective_hz": max(abs(v - target) for v in peaks.values())})
        return out

    def move(ov: dict[str, Any]) -> float:
        return sum(abs(v - base.param(k).default) / (base.param(k).range[1] - base.param(k).range[0])
                   for k, v in ov.items())

    reached = False
    steps = [(key, [{key: v} for v in grid]) for key, grid in ORDER]
    steps.append(("seat fallback (model.md §7: k_s, c_s)",
                  [{"seat.k_s": k, "seat.c_s": c} for k, c in FALLBACK]))
    for name, cands in steps:
        ev = evaluate(cands)
        best = min(ev, key=lambda e: (round(e["objective_hz"], 6), move(e["set"])))
        ok = best["objective_hz"] <= tol + 1e-9
        improves = not stages or best["objective_hz"] < stages[-1].chosen["objective_hz"] - 1e-9
        if improves:
            chosen.update(best["set"])
        stages.append(Stage(name, ev, best if improves else stages[-1].chosen, ok))
        if ok:
            reached = True
            break
    final = base.with_overrides(chosen)
    one_d = _run([final.with_overrides({"run.model": "1d", "run.seed": seed0 + s}) for s in range(seeds)],
                 workers)
    return {
        "target_hz": target, "tol_hz": tol, "models": list(models), "seeds": seeds,
        "stages": [{"name": s.name, "candidates": s.candidates, "chosen": s.chosen, "reached": s.reached}
                   for s in stages],
        "values": {k: {"from": base.param(k).default, "to": v} for k, v in chosen.items()},
        "reached": reached,
        "one_d_peak_hz": _peak(one_d), "one_d_target_hz": float(paper.TABLE6["1d"]["psd_peak_hz"].value),
    }


def calibrated_yaml(result: dict[str, Any], reasons: dict[str, str] | None = None) -> str:
    """A user config (plain values) of a :func:`calibrate` result, each entry commented.

    Parameters
    ----------
    result
        Output of :func:`calibrate`.
    reasons
        Optional key → extra comment text.

    Returns
    -------
    str
        YAML text loadable with ``--config``.
    """
    reasons = reasons or {}
    lines = ["# Calibrated parameter set (compactor_ros.study.calibrate; model.md §7, §10).",
             f"# Target: passive-seat PSD peak frequency {result['target_hz']:.3f} Hz on the "
             f"{'/'.join(result['models'])} models (Table 6), +-{result['tol_hz']:.3f} Hz; amplitudes are not"
             " matched.", "# Only 'estimate' values inside their config ranges, plus the model.md §7 seat "
             "fallback (k_s, c_s)."]
    tree: dict[str, Any] = {}
    for key, v in result["values"].items():
        if v["to"] == v["from"]:
            continue  # a stage that kept its default writes nothing
        node = tree
        *heads, leaf = key.split(".")
        for h in heads:
            node = node.setdefault(h, {})
        extra = f"; {reasons[key]}" if key in reasons else ""
        node[leaf] = f"{v['to']:g}  # {key} from {v['from']:g} to {v['to']:g}{extra}"

    def emit(node: dict[str, Any], depth: int) -> None:
        for k, v in node.items():
            if isinstance(v, dict):
                lines.append("  " * depth + f"{k}:")
                emit(v, depth + 1)
            else:
                lines.append("  " * depth + f"{k}: {v}")

    emit(tree, 0)
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m compactor_ros.study.calibrate``: diagnose, calibrate, print JSON, optionally write YAML."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m compactor_ros.study.calibrate", description=__doc__)
    ap.add_argument("--config", help="user YAML over config/compactor.yaml")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--no-diagnose", action="store_true")
    ap.add_argument("--yaml", metavar="FILE", help="write the calibrated set as a user config here")
    a = ap.parse_args(argv)
    cfg = load_config(a.config)
    out: dict[str, Any] = {}
    if not a.no_diagnose:
        out["diagnosis"] = diagnose(cfg, workers=a.workers)
    out["calibration"] = calibrate(cfg, seeds=a.seeds, workers=a.workers)
    if a.yaml:
        with open(a.yaml, "w") as fh:
            fh.write(calibrated_yaml(out["calibration"]))
    print(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

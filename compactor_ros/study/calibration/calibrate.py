"""``compactor calibrate``: fit ``estimate`` parameters inside their documented ranges.

Two modes share one fitting engine (:func:`compactor_ros.study.calibration.fit.fit`: differential evolution
over the ranges, then a bounded trust-region polish, identifiability from the Jacobian at the optimum):

* **targets** (:func:`calibrate_targets`) — metrics of named cases (vehicle model, seat, overrides) against
  target values with weights (:mod:`.targets`); every evaluation simulates every
  fitted case over the terrain seeds through :func:`compactor_ros.study.runner.run_configs` (process pool or
  Dask). Targets with weight 0 are held out: reported at the start and the end, never fitted.
* **system identification** (:func:`calibrate_bag`) — a recorded bag with seat and cab-floor IMUs: the
  recorded floor acceleration drives the seat rig (``rig.kind = samples``), and the seat parameters are
  fitted to the recorded seat acceleration sample by sample (:mod:`compactor_ros.study.calibration.sysid`).

Bounds are the parameters' ``range`` in config/compactor.yaml; only keys tagged ``estimate`` with a range
can be fitted (docs/calibration.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from compactor_ros.bag.csvfile import is_csv
from compactor_ros.bag.reader import list_topics
from compactor_ros.bag.runs import FLOOR_IMU, seat_topics, sibling
from compactor_ros.config import Config
from compactor_ros.errors import BagError, ConfigError
from compactor_ros.study.calibration import sysid
from compactor_ros.study.calibration.diagnose import run_diag, seat_spring_damper
from compactor_ros.study.calibration.fit import FitResult, fit, identifiability
from compactor_ros.study.calibration.targets import Targets, case_findings, case_metrics
from compactor_ros.study.reproduction.cases import inactive_reason
from compactor_ros.study.runner import Progress, SimTask, run_configs, run_tasks

__all__ = [
    "TARGET_REL_SD",
    "ParamSpec",
    "calibrate_bag",
    "calibrate_targets",
    "evaluate_targets",
    "param_specs",
]

#: Assumed standard deviation of a weight-1 target, relative to its value, for the parameter uncertainty
#: (a weight w is read as the inverse variance w/σ² of its target).
TARGET_REL_SD = 0.02
PSD_FMAX = 10.0  # Hz of the PSD kept per run (the targets' peaks lie below it)


@dataclass(frozen=True)
class ParamSpec:
    """A fitted parameter: key, unit, documented range and starting value."""

    key: str
    unit: str
    lo: float
    hi: float
    x0: float
    why: str


def param_specs(cfg: Config, keys: Sequence[str], used_by: Sequence[tuple[Config, str]] = ()
                ) -> list[ParamSpec]:
    """Validate ``--params``: known keys, tagged ``estimate``, numeric, with a range holding the value,
    and (given ``used_by``, the fitted runs' (config, seat)) in effect in at least one of those runs."""
    if not keys:
        raise ConfigError("--params: give at least one KEY")
    out: list[ParamSpec] = []
    for raw in keys:
        p = cfg.param(raw)  # unknown key -> ConfigError naming it
        key = p.key
        if any(s.key == key for s in out):
            raise ConfigError(f"--params: {key} given twice")
        if p.tag != "estimate":
            raise ConfigError(f"--params: {key} is tagged '{p.tag}', only 'estimate' parameters are fitted")
        if p.range is None or p.choices is not None:
            raise ConfigError(f"--params: {key} has no documented range to fit within")
        v = cfg.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"--params: {key} is not numeric")
        lo, hi = float(p.range[0]), float(p.range[1])
        if not lo < hi:
            raise ConfigError(f"--params: {key} has an empty range [{lo}, {hi}]")
        if not lo <= float(v) <= hi:
            raise ConfigError(f"--params: {key} = {v} is outside its range [{lo:g}, {hi:g}]")
        why_not = [inactive_reason(c, key, seat) for c, seat in used_by]
        if why_not and all(why_not):
            raise ConfigError(f"--params: {key} has no effect in the fitted runs: {why_not[0]}")
        out.append(ParamSpec(key, p.unit, lo, hi, float(v), p.why))
    return out


def _with(cfg: Config, specs: Sequence[ParamSpec], x: Sequence[float]) -> Config:
    return cfg.with_overrides({s.key: float(v) for s, v in zip(specs, x, strict=True)})


def evaluate_targets(
    cfg: Config,
    targets: Targets,
    specs: Sequence[ParamSpec],
    xs: Sequence[Sequence[float]],
    *,
    cases: Sequence[str] | None = None,
    seeds: int | None = None,
    workers: int = 1,
    dask: Any = None,
    findings: list[list[Any]] | None = None,
) -> list[dict[str, dict[str, float]]]:
    """Metrics per case (name → metric → value) for each parameter vector, all runs in one batch; with
    ``findings`` (a list) it is filled with each vector's findings over its cases' runs
    (:func:`compactor_ros.study.calibration.targets.case_findings`)."""
    names = list(cases) if cases is not None else list(targets.cases)
    cfgs, where = [], []
    for j, x in enumerate(xs):
        for name, _, c in targets.case_configs(_with(cfg, specs, x), names, seeds):
            cfgs.append(c)
            where.append((j, name))
    res = run_configs(cfgs, workers=workers, dask=dask, psd_fmax=PSD_FMAX)
    out: list[dict[str, dict[str, float]]] = [{} for _ in xs]
    for j in range(len(xs)):
        found: list[Any] = []
        for name in names:
            runs = [r for r, w in zip(res, where, strict=True) if w == (j, name)]
            out[j][name] = case_metrics(runs)
            if findings is not None:
                found += case_findings(name, runs)
        if findings is not None:
            findings.append(found)
    return out


def _residual(targets: Targets, metrics: dict[str, dict[str, float]]) -> np.ndarray:
    r = []
    for t in targets.fitted:
        v = metrics[t.case][t.metric]
        # log ratio: ≈ the relative error when small, symmetric and bounded when a start is far off
        r.append(math.sqrt(t.weight) * math.log(v / t.value) if math.isfinite(v) and v > 0 else 10.0)
    return np.asarray(r, dtype=float)


def _bar(total: int, label: str, progress: bool) -> Progress:
    return Progress(total, label, enabled=progress)


def _expected_evaluations(n: int, maxiter: int, popsize: int, polish: int, global_search: bool) -> int:
    npop = max(5, popsize * n)
    return 1 + (npop * (maxiter + 1) if global_search else 0) + (polish + 2) * (n + 1)


def _run_fit(batch: Any, specs: Sequence[ParamSpec], bar: Progress, runs_per_eval: int, **opts: Any
             ) -> FitResult:
    """:func:`fit` over the specs' ranges from their values, advancing ``bar`` by runs; closes the bar."""
    try:
        res = fit(batch, [s.x0 for s in specs], [(s.lo, s.hi) for s in specs],
                  on_batch=lambda k: bar.update(k * runs_per_eval), **opts)
        bar.finish()
        return res
    finally:
        bar.close()


def _summary(specs: Sequence[ParamSpec], fr: FitResult, ident: dict[str, Any]) -> dict[str, Any]:
    keys = [s.key for s in specs]
    return {
        "params": {k: float(v) for k, v in zip(keys, fr.x, strict=True)},
        "initial": {s.key: s.x0 for s in specs},
        "bounds": {s.key: [s.lo, s.hi] for s in specs},
        "units": {s.key: s.unit for s in specs},
        "residual": {
            "cost": fr.cost,
            "cost_initial": fr.cost0,
            "norm": float(np.linalg.norm(fr.residual)),
            "norm_initial": math.sqrt(2 * fr.cost0),
            "components": [float(v) for v in fr.residual],
        },
        "identifiability": ident,
        "evaluations": fr.evaluations,
        "stages": fr.stages,
    }


#: FIT_POOR: R² of the fitted seat acceleration below which a time-domain fit is a warning, and below which
#: it is invalid (the fitted model predicts the record worse than zero does) (docs/validity.md).
FIT_R2_WARN = 0.5
FIT_R2_INVALID = 0.0


def fit_findings(res: dict[str, Any], r2: float | None = None) -> list[dict[str, Any]]:
    """Findings on the fit itself (docs/validity.md): FIT_AT_BOUND per fitted parameter on a bound of its
    range (:func:`~compactor_ros.validity.bound_sides`, as OPTIMUM_AT_BOUND), and, for a time-domain fit
    (``r2``), FIT_POOR below :data:`FIT_R2_WARN` (invalid, the fit withheld, below :data:`FIT_R2_INVALID`)."""
    from compactor_ros.validity import bound_sides, finding

    out = []
    for k, x in res["params"].items():
        lo, hi = res["bounds"][k]
        for side, b in bound_sides(x, lo, hi):
            out.append(finding(
                "FIT_AT_BOUND", f"{k} = {x:.6g} {res['units'][k]} is on the {side} bound {b:g} of its "
                f"range [{lo:g}, {hi:g}]: the record wants a value outside what the configuration calls "
                "plausible, or the model does not describe it (another seat, swapped channels)",
                value=x, limit=b, unit=res["units"][k] or None, source=k, bound=side))
    if r2 is not None and math.isfinite(r2) and r2 < FIT_R2_WARN:
        bad = r2 < FIT_R2_INVALID
        out.append(finding(
            "FIT_POOR", f"the fitted seat explains {100 * max(r2, 0.0):.0f} % of the recorded seat "
            f"acceleration's variance (R² {r2:.3g} < {FIT_R2_WARN:g})"
            + (": it predicts the record worse than zero does, so the fitted values mean nothing: seat and "
               "floor channels swapped, another seat type (--seat), or a floor measured elsewhere?" if bad
               else ": the model reproduces the record only in part (noise, friction, another seat type?)"),
            severity="invalid" if bad else "warning", invalidates=("fit",) if bad else (),
            value=r2, limit=FIT_R2_INVALID if bad else FIT_R2_WARN, unit="", source="fit"))
    return [f.to_dict() for f in out]


def calibrate_targets(
    cfg: Config,
    targets: Targets,
    keys: Sequence[str],
    *,
    seeds: int | None = None,
    workers: int = 1,
    dask: Any = None,
    progress: bool = False,
    seed: int = 0,
    maxiter: int = 8,
    popsize: int = 5,
    polish: int = 6,
    global_search: bool = True,
    transmissibility: bool = True,
) -> dict[str, Any]:
    """Fit ``keys`` so that the cases' metrics meet the fitted targets; report the held-out ones too.

    Parameters
    ----------
    cfg
        Base configuration (``--config``/``--set``): its values of ``keys`` are the starting point.
    targets
        A loaded targets file.
    keys
        Parameters to fit (``estimate`` with a range).
    seeds
        Terrain seeds per case (default: the file's ``seeds``).
    workers, dask
        Local processes or a Dask scheduler (:func:`compactor_ros.study.runner.run_configs`).
    progress
        Progress bar on stderr.
    seed
        Seed of the optimiser's population (the fit is deterministic for it).
    maxiter, popsize, polish
        Differential-evolution generations, population per parameter, polish iterations.
    global_search
        ``False``: local polish from the starting point only.
    transmissibility
        Also run the first passive case at the start and the fitted values for the seat/floor
        transmissibility of the report.

    Returns
    -------
    dict
        ``params``, ``initial``, ``bounds``, ``residual``, ``targets`` (per target: value, initial, fitted,
        errors, fitted or held out), ``identifiability``, ``evaluations``, ``runs``, ``wall_s``, ...
    """
    t0 = time.perf_counter()
    n_seeds = targets.seeds if seeds is None else int(seeds)
    if n_seeds < 1:
        raise ConfigError(f"--seeds: must be a positive integer, got {n_seeds}")
    fit_cases = sorted({t.case for t in targets.fitted}, key=list(targets.cases).index)
    specs = param_specs(cfg, keys, [(c, str(c.get("run.seat")))
                                    for _, _, c in targets.case_configs(cfg, fit_cases, seeds=1)])
    per_eval = len(fit_cases) * n_seeds
    bar = _bar(_expected_evaluations(len(specs), maxiter, popsize, polish, global_search) * per_eval,
               "calibrate", progress)

    def batch(xs: list[np.ndarray]) -> list[np.ndarray]:
        ms = evaluate_targets(cfg, targets, specs, xs, cases=fit_cases, seeds=n_seeds, workers=workers,
                              dask=dask)
        return [_residual(targets, m) for m in ms]

    fr = _run_fit(batch, specs, bar, per_eval, seed=seed, maxiter=maxiter, popsize=popsize,
                  polish_nfev=polish, global_search=global_search)
    ident = identifiability(fr, [s.key for s in specs], rel_sd=TARGET_REL_SD)
    found: list[list[Any]] = []
    both = evaluate_targets(cfg, targets, specs, [fr.x0, fr.x], seeds=n_seeds, workers=workers, dask=dask,
                            findings=found)
    rows = _target_rows(targets, both)
    out = {"mode": "targets", "targets_file": targets.path, "targets_source": targets.source,
           **_summary(specs, fr, ident), "targets": rows, "seeds": n_seeds, "seed": seed,
           "runs": fr.evaluations * per_eval + 2 * len(targets.cases) * n_seeds, "config_source": cfg.source,
           "target_rel_sd": TARGET_REL_SD,
           "cases": {k: {"model": c.model, "seat": c.seat, "overrides": c.overrides}
                     for k, c in targets.cases.items()},
           # the runs at the fitted values: what `compactor sim` of each case would report (docs/validity.md)
           "warnings": [f.to_dict() for f in found[1]],
           "valid": not any(f.severity == "invalid" for f in found[1])}
    out["warnings"] += fit_findings(out)
    if transmissibility:
        out["transmissibility"] = _vehicle_transmissibility(cfg, targets, specs, fr, n_seeds, workers, dask)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _target_rows(targets: Targets, both: Sequence[dict[str, dict[str, float]]]) -> list[dict[str, Any]]:
    """Per target its value, the metric at the start and the fit (``both``), the errors and its role."""
    rows = []
    for t in targets.targets:
        v0, v1 = both[0][t.case][t.metric], both[1][t.case][t.metric]
        c = targets.cases[t.case]
        rows.append({"label": t.label, "case": t.case, "model": c.model, "seat": c.seat, "metric": t.metric,
                     "target": t.value, "initial": v0, "fitted": v1, "weight": t.weight, "source": t.source,
                     "role": "fitted" if t.weight > 0 else "held out",
                     "error_pct_initial": 100 * (v0 - t.value) / t.value,
                     "error_pct": 100 * (v1 - t.value) / t.value})
    return rows


def _vehicle_transmissibility(
    cfg: Config,
    targets: Targets,
    specs: Sequence[ParamSpec],
    fr: FitResult,
    seeds: int,
    workers: int,
    dask: Any,
) -> dict[str, Any] | None:
    """H1 seat/floor transmissibility (comfort.transmissibility, the estimator of the bag mode and of
    ``compactor sim``) of the first passive case (seed 0) at the initial and the fitted parameters."""
    name = next((k for k, c in targets.cases.items() if c.seat == "passive"), None)
    if name is None:
        return None
    cs = [targets.case_configs(_with(cfg, specs, x), [name], 1)[0][2] for x in (fr.x0, fr.x)]
    res = run_tasks(run_diag, [SimTask.from_config(c) for c in cs], workers=min(workers, 2), dask=dask)
    curves = sysid.transmissibility_curves("H1 = G_floor,seat / G_floor,floor (Welch), simulated",
                                           {lab: r["h1"] for lab, r in zip(("initial", "fitted"), res,
                                                                           strict=True)})
    return {"case": name, **curves}


def _recording(cfg: Config, bag: str, seat_topic: str | None, floor_topic: str | None,
               csv_options: dict[str, Any], gravity: str | None, units: str | None
               ) -> tuple[sysid.Recording, str, str, dict[str, Any] | None, list[dict[str, Any]]]:
    """The record (gravity removed) from a bag or a CSV through the one measurement path
    (compactor_ros.measure: units, gravity, grid, timing and signal checks), the seat and floor topics
    (CSV: columns) it came from, for a CSV the reader's choices, and the checks' findings (JSON form)."""
    from compactor_ros.measure import evaluate_measurement, from_bag, from_csv

    if is_csv(bag):
        m = from_csv(bag, gravity=gravity, units=units, cfg=cfg, need_floor=True, **csv_options)
    else:
        if floor_topic is None:
            seat_topic, found, ns = seat_topics(list_topics(bag), seat_topic, None, path=str(bag),
                                                option="--seat-topic")
            floor_topic = found if found is not None else sibling(ns, FLOOR_IMU)
        try:
            m = from_bag(bag, topic=seat_topic, floor_topic=floor_topic, gravity=gravity, units=units,
                         cfg=cfg)
        except BagError as exc:
            raise ConfigError(f"--bag: {exc}") from None
        if m.floor is None:
            raise ConfigError(f"--bag {bag}: no floor IMU {floor_topic} in the bag (--floor-topic)")
    if m.n < 3:
        raise ConfigError(f"{bag}: fewer than 3 samples")
    checked = evaluate_measurement(m, cfg)
    t = m.t0_s + np.arange(m.n) / m.fs_hz
    rec = sysid.Recording(str(bag), t, np.asarray(m.floor["z"], float), t.copy(),
                          np.asarray(m.seat["z"], float))
    csv_source = m.info.get("csv")
    if csv_source is not None:
        csv_source = {**csv_source, "notes": list(m.notes)}
    return rec, m.name, str(m.floor_name), csv_source, checked["warnings"]


def _default_warmup(cfg: Config, seat: str, rec: sysid.Recording) -> float:
    """Six decay times 2 m_s/c_s of the starting seat, at least 2 s, at most a third of the record [s]."""
    c_s = seat_spring_damper(cfg.with_overrides({"run.seat": seat}))[1]
    span = float(min(rec.t_floor[-1], rec.t_seat[-1]))
    return float(min(max(2.0, 12.0 * float(cfg.get("seat.mass")) / c_s), span / 3))


def _fit_rows(source: str, meas: np.ndarray, scale: float, sims: Sequence[np.ndarray]
              ) -> tuple[list[dict[str, Any]], list[float]]:
    """The time-domain fit's report rows (NMSE fitted, a_rms implied) at the start and the optimum
    (``sims``), and the two NMSEs."""
    nmse = [float(np.mean((s - meas) ** 2) / scale**2) for s in sims]
    rms_sim = [float(np.sqrt(np.mean(s**2))) for s in sims]
    rows = [
        {
            "label": "seat acceleration NMSE",
            "metric": "nmse",
            "target": 0.0,
            "initial": nmse[0],
            "fitted": nmse[1],
            "role": "fitted",
            "weight": 1.0,
            "source": source,
        },
        {
            "label": "seat a_rms",
            "metric": "a_rms",
            "target": scale,
            "initial": rms_sim[0],
            "fitted": rms_sim[1],
            "role": "fitted (implied)",
            "weight": 0.0,
            "source": source,
            "error_pct_initial": 100 * (rms_sim[0] - scale) / scale,
            "error_pct": 100 * (rms_sim[1] - scale) / scale,
        },
    ]
    return rows, nmse


def _fit_to_record(base: Config, rec: sysid.Recording, specs: Sequence[ParamSpec], meas: np.ndarray,
                   scale: float, *, workers: int, dask: Any, progress: bool, seed: int, maxiter: int,
                   popsize: int, polish: int, global_search: bool
                   ) -> tuple[FitResult, dict[str, Any], list[np.ndarray]]:
    """Fit the rig's seat to the recorded seat acceleration ``meas`` (residual normalised by its r.m.s.
    ``scale`` and length); the fit, its identifiability and the rig runs at the start and the optimum."""
    norm = 1.0 / (scale * math.sqrt(meas.size))
    bar = _bar(_expected_evaluations(len(specs), maxiter, popsize, polish, global_search), "calibrate",
               progress)

    def run(xs: Sequence[np.ndarray]) -> list[np.ndarray]:
        values = [{s.key: float(v) for s, v in zip(specs, x, strict=True)} for x in xs]
        return sysid.run_rig(base, rec, values, workers=workers, dask=dask)

    def batch(xs: list[np.ndarray]) -> list[np.ndarray]:
        return [(s - meas) * norm for s in run(xs)]

    fr = _run_fit(batch, specs, bar, 1, seed=seed, maxiter=maxiter, popsize=popsize, polish_nfev=polish,
                  global_search=global_search)
    return fr, identifiability(fr, [s.key for s in specs], rel_sd=None), run((fr.x0, fr.x))


def calibrate_bag(
    cfg: Config,
    bag: str,
    keys: Sequence[str],
    *,
    seat: str = "passive",
    seat_topic: str | None = None,
    floor_topic: str | None = None,
    workers: int = 1,
    dask: Any = None,
    progress: bool = False,
    seed: int = 0,
    maxiter: int = 8,
    popsize: int = 5,
    polish: int = 8,
    global_search: bool = True,
    warmup_s: float | None = None,
    time_column: str | None = None,
    seat_column: str | None = None,
    floor_column: str | None = None,
    gravity: str | None = None,
    units: str | None = None,
    time_unit: str | None = None,
) -> dict[str, Any]:
    """System identification: replay the recorded floor through the seat rig, fit the seat to the record.

    Parameters
    ----------
    cfg
        Base configuration; ``run.seat`` is set to ``seat``, the rig to the recorded floor.
    bag
        rosbag2 (MCAP file or directory) with both IMU topics (sensor_msgs/msg/Imu, gravity included), or a
        CSV file (detected by content, :func:`compactor_ros.bag.csvfile.is_csv`) with a time, a seat and a
        floor column, read as the same series (``time_column``, ``seat_column``, ``floor_column``,
        ``gravity``, ``units``, ``time_unit``: :func:`compactor_ros.measure.from_csv`); a bag or CSV whose
        units or gravity contradict the values is refused, and the record's checks (saturation, dead
        channels, gaps, rate, length) are the result's ``warnings``.
    keys
        Seat parameters to fit (``estimate`` with a range).
    seat
        Seat mechanics of the record: 'passive' or 'nss'.
    seat_topic, floor_topic
        IMU topics; None: ``/seat/imu``, else the bag's one ``*/seat/imu``, and the seat topic's sibling
        ``<ns>/cab_floor/imu`` (:func:`compactor_ros.bag.runs.seat_topics`; a bag of several runs needs
        ``seat_topic``).
    warmup_s
        Start of the compared interval [s]: the rig's start transient (the seat starts at rest) is skipped;
        default six decay times 2 m_s/c_s of the starting seat, at least 2 s, at most a third of the record.

    Returns
    -------
    dict
        As :func:`calibrate_targets`, with ``targets`` describing the time-domain fit (NMSE, R², a_rms) and
        ``transmissibility`` (measured and simulated |H1(f)| before and after the fit).
    """
    t0 = time.perf_counter()
    if seat not in ("passive", "nss"):
        raise ConfigError(f"--seat: {seat!r} is not one of passive, nss")
    csv_options = {"time_column": time_column, "seat_column": seat_column, "floor_column": floor_column,
                   "time_unit": time_unit}
    if not is_csv(bag) and any(v is not None for v in csv_options.values()):
        given = next(k for k, v in csv_options.items() if v is not None)
        raise ConfigError(f"--{given.replace('_', '-')}: applies to a CSV file, {bag} is not one")
    rec, seat_topic, floor_topic, csv_source, findings = _recording(
        cfg, bag, seat_topic, floor_topic, csv_options if is_csv(bag) else {}, gravity, units)
    if warmup_s is None:
        warmup_s = _default_warmup(cfg, seat, rec)
    base = sysid.rig_config(cfg, rec, seat=seat, warmup_s=warmup_s)
    specs = param_specs(base, keys, [(base, seat)])
    meas = rec.seat_on(sysid.sim_times(base))
    scale = float(np.sqrt(np.mean(meas**2)))
    if not scale > 0:
        raise ConfigError(f"{bag}: {seat_topic}: the recorded seat acceleration is zero")
    fr, ident, sims = _fit_to_record(base, rec, specs, meas, scale, workers=workers, dask=dask,
                                     progress=progress, seed=seed, maxiter=maxiter, popsize=popsize,
                                     polish=polish, global_search=global_search)
    rows, nmse = _fit_rows(f"{bag} {seat_topic}", meas, scale, sims)
    fs = 1.0 / float(base.get("run.dt_exchange"))
    floor = rec.floor_on(sysid.sim_times(base))
    out = {"mode": "bag", "bag": str(bag), "seat": seat, "topics": {"seat": seat_topic, "floor": floor_topic},
           "csv": csv_source, **_summary(specs, fr, ident), "targets": rows,
           "r2": {"initial": 1 - nmse[0], "fitted": 1 - nmse[1]}, "seed": seed, "runs": fr.evaluations + 2,
           "config_source": cfg.source, "recording": rec.describe(), "compared_s": float(meas.size / fs),
           "transmissibility": sysid.transmissibility_h1(floor, meas, sims, fs)}
    out["warnings"] = [*findings, *fit_findings(out, r2=1 - nmse[1])]  # the record's, then the fit's
    out["valid"] = not any(w["severity"] == "invalid" for w in out["warnings"])
    out["wall_s"] = time.perf_counter() - t0
    return out

"""``compactor optimize``: a seat design search under the constraints a seat must meet.

The problem (docs/optimize.md)::

    minimise   J(x) = mean over the terrain seeds of a comfort metric of the seat (a_w, VDV, ...)
    over       x = chosen numeric parameters, each inside its range (config range, narrowed by --range)
    subject to max over seeds of r.m.s. |e|   <= travel_rms limit      (suspension travel, recorded interval)
               max over seeds of peak |e|     <= travel_peak limit     (default: the end-stop clearance)
               end-stop engagements            = 0                      (recorded interval, every seed)
               max over seeds of |u_c|        <= force limit           (seats with a controller only)
               static deflection               <= static-sag limit      (default: the end-stop clearance;
                                                                         when a searched key changes it)

The search is deterministic for its seed: a Latin-hypercube design of experiments over the box (one batch,
run in parallel on local processes or a Dask cluster), then a local, derivative-free constrained refinement
(COBYLA on the unit box) from the best point found, both inside one evaluation budget. The answer is the best
evaluated design by the feasibility rule (any feasible design beats any infeasible one; feasible designs by
objective, infeasible ones by total constraint violation), so it is always a design that was simulated.
The optimum and the starting (configuration) design are then re-run on other terrain seeds (out of sample):
the report says how much of the gain survives.

Every candidate is checked by the run checks of :func:`compactor_ros.sim.checks.run_findings` (end-stops
with the one definition every tool uses, force limit, blow-up, static sag); the report carries them
(``warnings``) with OPTIMUM_AT_BOUND (an optimum within 1 % of a range bound) and DESIGN_INFEASIBLE
(docs/validity.md). A design whose run diverges is kept as an infeasible point (NUMERICAL_BLOWUP), not an
error of the whole search.

Pure numerics and study logic: nothing here imports rclpy.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import qmc

from compactor_ros.catalogue import METRIC_UNITS, has_controller
from compactor_ros.config import Config, load_config, nest
from compactor_ros.errors import CompactorError, ConfigError, did_you_mean
from compactor_ros.study.runner import Progress, SimTask, run_tasks, warm_jit
from compactor_ros.study.stats import summarize
from compactor_ros.validity import BOUND_FRACTION, Finding, bound_sides, finding, findings_from, merge

__all__ = [
    "OBJECTIVES",
    "DesignSpec",
    "Limits",
    "default_limits",
    "design_findings",
    "design_specs",
    "optimize",
    "optimum_yaml",
    "pareto_front",
    "parse_ranges",
    "run_design_task",
]

#: Objectives: metric of ``ComfortResult.to_dict()`` → (unit, description). All are minimised.
OBJECTIVES: dict[str, tuple[str, str]] = {
    "a_w": (METRIC_UNITS["a_w"], "frequency-weighted r.m.s. acceleration (ISO 2631-1 6.4.2, eq 1)"),
    "vdv": (METRIC_UNITS["vdv"], "vibration dose value (ISO 2631-1 6.3.2, eq 5)"),
    "psd_peak_below_4hz": (METRIC_UNITS["psd_peak_below_4hz"],
                           "maximum of the raw seat-acceleration Welch PSD below 4 Hz"),
    "a_rms": (METRIC_UNITS["a_rms"], "plain r.m.s. of the seat acceleration (the paper's eq 23)"),
    "mtvv": (METRIC_UNITS["mtvv"], "maximum transient vibration value (ISO 2631-1 6.3.1, eq 3)"),
}

#: Parameter tags that are not design quantities: run settings and standard (ISO, textbook) constants.
_NOT_DESIGN_TAGS = ("run", "standard", "derived")

#: Which seat variants use a seat spring/damper key (config/compactor.yaml: seat.passive.* serves the passive
#: and SAC seats, seat.k_s / seat.c_s the NSS and SAC+NSS seats).
_SEAT_USE: dict[str, tuple[str, ...]] = {
    "seat.passive.": ("passive", "sac"),
    "seat.k_s": ("nss", "sac+nss"),
    "seat.c_s": ("nss", "sac+nss"),
}


# --- parameters ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DesignSpec:
    """One searched parameter: key, unit, tag, search bounds, the start (configuration) value."""

    key: str
    unit: str
    tag: str
    lo: float
    hi: float
    start: float
    declared: tuple[float, float] | None

    def x_of(self, u: float) -> float:
        """Physical value of the unit-box coordinate ``u`` ∈ [0, 1]."""
        return self.lo + min(max(float(u), 0.0), 1.0) * (self.hi - self.lo)

    def u_of(self, x: float) -> float:
        """Unit-box coordinate of ``x`` (not clipped)."""
        return (float(x) - self.lo) / (self.hi - self.lo)


def _num(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f"--range {what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ConfigError(f"--range {what}: bounds must be finite, got {text!r}")
    return v


def parse_ranges(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["k=lo:hi", ...]`` → ``{k: (lo, hi)}``; ConfigError naming the item when malformed."""
    out: dict[str, tuple[float, float]] = {}
    for raw in items:
        key, eq, rest = str(raw).partition("=")
        key = key.strip()
        if not eq or not key or rest.count(":") != 1:
            raise ConfigError(f"--range {raw!r}: expected KEY=LO:HI")
        a, b = rest.split(":")
        lo, hi = _num(a.strip(), raw), _num(b.strip(), raw)
        if not lo < hi:
            raise ConfigError(f"--range {raw}: LO must be below HI")
        if key in out:
            raise ConfigError(f"--range: {key} given twice")
        out[key] = (lo, hi)
    return out


def _seat_reason(key: str, seat: str) -> str | None:
    for prefix, seats in _SEAT_USE.items():
        if key == prefix or (prefix.endswith(".") and key.startswith(prefix)):
            return None if seat in seats else f"seat {seat} does not use it (used by {', '.join(seats)})"
    return None


def design_specs(cfg: Config, keys: Sequence[str], ranges: Mapping[str, tuple[float, float]] | None = None
                 ) -> list[DesignSpec]:
    """Validate ``--params`` and ``--range`` against the configuration.

    A parameter must be known, numeric, a design or estimate quantity (not a run setting or a standard
    constant), in effect for the configured model and seat, and have bounds: its declared ``range`` in
    config/compactor.yaml, optionally narrowed by ``ranges``; a key with no declared range needs a ``ranges``
    entry, which must then respect the key's hard limits and checks. Every failure is one ConfigError line.
    """
    from compactor_ros.study.reproduction.cases import inactive_reason

    ranges = dict(ranges or {})
    if not keys:
        raise ConfigError("--params: give at least one KEY")
    seat = str(cfg.get("run.seat"))
    out: list[DesignSpec] = []
    for raw in keys:
        key = str(raw).strip()
        if key not in cfg.params:
            raise ConfigError(f"--params: unknown parameter '{key}'{did_you_mean(key, cfg.params)}")
        p = cfg.param(key)
        if any(s.key == key for s in out):
            raise ConfigError(f"--params: {key} given twice")
        v = cfg.get(key)
        if p.choices is not None or isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"--params: {key} is not a continuous number (it is a choice or a flag)")
        if isinstance(p.default, int):
            raise ConfigError(f"--params: {key} is an integer setting, not a continuous design parameter")
        if p.tag in _NOT_DESIGN_TAGS:
            raise ConfigError(f"--params: {key} is tagged '{p.tag}', not a design or estimate parameter")
        why = _seat_reason(key, seat) or inactive_reason(cfg, key, seat)
        if why:
            raise ConfigError(f"--params: {key} has no effect here: {why}")
        declared = (float(p.range[0]), float(p.range[1])) if p.range is not None else None
        if key in ranges:
            lo, hi = ranges.pop(key)
            if declared is not None and not (declared[0] <= lo and hi <= declared[1]):
                raise ConfigError(f"--range {key}={lo:g}:{hi:g}: outside its declared range "
                                  f"[{declared[0]:g}, {declared[1]:g}] (--range only narrows it)")
            if declared is None:
                for b in (lo, hi):  # hard limits and checks (positive, nonnegative) of the key
                    p.validate(float(b))
        elif declared is not None:
            lo, hi = declared
        else:
            raise ConfigError(f"--params: {key} has no declared range in config/compactor.yaml; "
                              f"give one with --range {key}=LO:HI")
        if not lo < hi:
            raise ConfigError(f"--params: {key} has an empty range [{lo:g}, {hi:g}]")
        out.append(DesignSpec(key, p.unit, p.tag, float(lo), float(hi), float(v), declared))
    if ranges:
        k = next(iter(ranges))
        raise ConfigError(f"--range {k}: not one of --params ({', '.join(s.key for s in out)})")
    return out


# --- constraints ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Limits:
    """Constraint limits; ``force_n`` None when the seat has no controller (no actuator)."""

    travel_rms_m: float
    travel_peak_m: float
    force_n: float | None
    sources: dict[str, str] = field(default_factory=dict)
    #: Limit on the static deflection [m] (sim/checks.static_sag); None: not a constraint.
    static_sag_m: float | None = None


#: Default r.m.s. travel limit as a fraction of the end-stop clearance: a Gaussian deflection exceeds
#: 3 σ in 0.27 % of the time, so σ <= clearance/3 keeps the stops out of normal use (docs/optimize.md).
RMS_FRACTION_OF_CLEARANCE = 1.0 / 3.0


def default_limits(cfg: Config, travel_rms: float | None = None, travel_peak: float | None = None,
                   force: float | None = None, static_sag: float | None = None) -> Limits:
    """The limits of the configured seat, with the given ones taking precedence (ConfigError if <= 0).

    The static-sag limit defaults to the end-stop clearance (docs/optimize.md); :func:`optimize` applies
    it only when a searched parameter changes the static deflection (:data:`SAG_KEYS`).
    """
    clr = float(cfg.get("seat.end_stop.clearance"))
    src = {}
    given = (("--max-travel-rms", travel_rms), ("--max-travel-peak", travel_peak), ("--max-force", force),
             ("--max-static-sag", static_sag))
    for name, v in given:
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ConfigError(f"{name}: must be a positive number, got {v!r}")
    if travel_peak is None:
        travel_peak = clr
        src["travel_peak_m"] = "seat.end_stop.clearance"
    else:
        src["travel_peak_m"] = "--max-travel-peak"
    if travel_rms is None:
        travel_rms = clr * RMS_FRACTION_OF_CLEARANCE
        src["travel_rms_m"] = "seat.end_stop.clearance / 3"
    else:
        src["travel_rms_m"] = "--max-travel-rms"
    controlled = has_controller(str(cfg.get("run.seat")))
    if controlled:
        if force is None:
            force = float(cfg.get("controller.f_max"))
            src["force_n"] = "controller.f_max"
        else:
            src["force_n"] = "--max-force"
    elif force is not None:
        raise ConfigError(f"--max-force: seat {cfg.get('run.seat')} has no actuator (no controller)")
    if static_sag is None:
        static_sag = clr
        src["static_sag_m"] = "seat.end_stop.clearance"
    else:
        src["static_sag_m"] = "--max-static-sag"
    return Limits(float(travel_rms), float(travel_peak), float(force) if controlled else None, src,
                  float(static_sag))


#: Keys that change the seat's static deflection (sim/checks.static_sag): searching one of them makes the
#: static-sag limit a constraint of the search.
SAG_KEYS = ("seat.passive.k_s", "seat.k_s", "seat.mass", "seat.nss.m_adj", "seat.nss.alpha", "seat.nss.a",
            "seat.nss.beta1", "seat.nss.beta2", "seat.end_stop.clearance", "gravity")


def _sag_active(specs: Sequence[DesignSpec]) -> bool:
    return any(s.key in SAG_KEYS for s in specs)


# --- one simulation ---------------------------------------------------------------------------------------

def run_design_task(task: SimTask) -> dict[str, Any]:
    """Simulate one design on one seed (worker entry point): comfort metrics and constraint quantities.

    Travel is the suspension deflection e from static equilibrium over the recorded interval (the warm-up's
    start transient is excluded like every output, docs/architecture.md): its r.m.s. and peak |e| [m], and
    the number of end-stop engagements in the recorded interval by the one definition of every tool
    (:func:`compactor_ros.sim.checks.end_stops`: entries into |e| > seat.end_stop.clearance at the plant's
    substeps; a contact carried over from the warm-up counts as one). ``max_force_n`` is the peak |u_c| of
    the controller's command over the recorded interval [N]. ``warnings``: the run's findings (comfort and
    run checks). A run that diverges gives ``diverged`` True and NUMERICAL_BLOWUP instead of numbers.
    """
    try:
        cfg = load_config(None, overrides=task.values)
    except ConfigError as err:
        raise CompactorError(f"worker cannot rebuild the client's configuration ({err})") from None
    if cfg.digest() != task.digest:
        raise CompactorError("worker rebuilt a different configuration (digest mismatch): the worker's "
                             "compactor_ros/config schema differs from the client's")
    from compactor_ros.sim import simulate
    from compactor_ros.sim.checks import BlowupError

    t0 = time.perf_counter()
    try:
        res = simulate(cfg)
    except BlowupError as err:
        f = finding("NUMERICAL_BLOWUP", str(err), source="simulation", clause="product rule: finite state")
        return {"digest": task.digest, "diverged": True, "metrics": {k: math.nan for k in OBJECTIVES},
                "travel_rms_m": math.inf, "travel_peak_m": math.inf, "end_stop_hits": 0,
                "max_force_n": math.inf, "warnings": [f.to_dict()], "wall_s": time.perf_counter() - t0}
    c = res.comfort().to_dict()
    e = np.asarray(res.e, dtype=float)
    rec = res.end_stops()["recorded"]
    hits = int(rec["hits"]) + int(bool(rec["in_contact_at_start"]))
    u = np.asarray(res.u, dtype=float)
    return {
        "digest": task.digest,
        "diverged": False,
        "metrics": {k: float(c[k]) for k in OBJECTIVES},
        "travel_rms_m": float(np.sqrt(np.mean(e * e))),
        "travel_peak_m": float(rec["max_abs_e_m"]),
        "end_stop_hits": hits,
        "max_force_n": float(np.max(np.abs(u))) if u.size else 0.0,
        "warnings": [f.to_dict() for f in res.all_findings()],
        "wall_s": time.perf_counter() - t0,
    }


def _seed_findings(per_seed: Sequence[Mapping[str, Any]], seeds: Sequence[int]) -> list[dict[str, Any]]:
    """The findings of one design over its seeds: one per code (the first seed's text), with the seeds on
    which it fired."""
    out: dict[str, dict[str, Any]] = {}
    for r, sd in zip(per_seed, seeds, strict=True):
        for w in r.get("warnings") or ():
            d = out.setdefault(w["code"], {**w, "seeds": []})
            d["seeds"].append(int(sd))
    return list(out.values())


# --- the search -------------------------------------------------------------------------------------------

class _Budget(Exception):
    """The evaluation budget is spent (stops the local stage)."""


class _SharedBar(Progress):
    """One bar over every batch of the search: ``run_tasks`` must not finish its line between batches."""

    def close(self) -> None:
        pass

    def end(self) -> None:
        self.finish()
        Progress.close(self)


def _violation(p: Mapping[str, Any], lim: Limits) -> float:
    """Total normalised constraint violation (0 = feasible): Σ max(0, value/limit − 1) + end-stop hits;
    infinite for a design whose run diverged."""
    if p.get("diverged"):
        return math.inf
    v = max(0.0, p["travel_rms_m"] / lim.travel_rms_m - 1.0)
    v += max(0.0, p["travel_peak_m"] / lim.travel_peak_m - 1.0)
    if lim.force_n is not None:
        v += max(0.0, p["max_force_n"] / lim.force_n - 1.0)
    if lim.static_sag_m is not None and p.get("static_sag_m") is not None:
        v += max(0.0, p["static_sag_m"] / lim.static_sag_m - 1.0)
    return v + float(p["end_stop_hits"])


def _rank(p: Mapping[str, Any]) -> tuple[int, float]:
    """Feasibility rule (Deb 2000): feasible before infeasible; then objective, resp. violation."""
    return (0, p["objective"]) if p["violation"] == 0.0 else (1, p["violation"])


def pareto_front(f: Sequence[float], g: Sequence[float]) -> list[int]:
    """Indices of the points not dominated when both ``f`` and ``g`` are minimised, sorted by ``g``.

    A point is dominated if another is no worse in both and better in one.
    """
    fa, ga = np.asarray(f, dtype=float), np.asarray(g, dtype=float)
    order = np.lexsort((fa, ga))  # by g, ties by f
    front, best = [], math.inf
    for i in order:
        if math.isfinite(fa[i]) and fa[i] < best:
            front.append(int(i))
            best = float(fa[i])
    return front


class _Evaluator:
    """Evaluates designs (unit-box points) over the seeds, in batches; caches by point."""

    def __init__(self, cfg: Config, specs: Sequence[DesignSpec], objective: str, seeds: Sequence[int],
                 lim: Limits, budget: int, workers: int, dask: Any, bar: Progress) -> None:
        self.cfg, self.specs, self.objective, self.seeds = cfg, list(specs), objective, list(seeds)
        self.lim, self.budget, self.workers, self.dask, self.bar = lim, budget, workers, dask, bar
        self.points: list[dict[str, Any]] = []
        self._cache: dict[bytes, int] = {}
        self.runs = 0

    def config(self, x: Sequence[float], seed: int) -> Config:
        ov: dict[str, Any] = {s.key: float(v) for s, v in zip(self.specs, x, strict=True)}
        ov["run.seed"] = int(seed)
        return self.cfg.with_overrides(ov)

    def simulate(self, xs: Sequence[Sequence[float]], seeds: Sequence[int]) -> list[list[dict[str, Any]]]:
        """Raw per-seed results of designs ``xs`` (physical values) on ``seeds``, one batch."""
        tasks = [SimTask.from_config(self.config(x, s)) for x in xs for s in seeds]
        res = run_tasks(run_design_task, tasks, workers=self.workers, dask=self.dask, progress=self.bar,
                        label="optimize")
        self.runs += len(tasks)
        k = len(seeds)
        return [res[i * k:(i + 1) * k] for i in range(len(xs))]

    def summarise(self, x: Sequence[float], per_seed: list[dict[str, Any]], seeds: Sequence[int]
                  ) -> dict[str, Any]:
        from compactor_ros.sim.checks import static_sag

        obj = np.array([r["metrics"][self.objective] for r in per_seed], dtype=float)
        diverged = any(r.get("diverged") for r in per_seed)
        sag = static_sag(self.config(x, seeds[0]))
        p: dict[str, Any] = {
            "x": {s.key: float(v) for s, v in zip(self.specs, x, strict=True)},
            "objective": float(obj.mean()),
            "objective_sd": float(obj.std(ddof=1)) if obj.size > 1 else 0.0,
            # the Student-t 95 % CI half-width of the seed mean (study.stats; None for one seed): the
            # trade-off figure's error bars
            "objective_ci95_half": summarize(obj)["ci95_half"],
            "objective_per_seed": obj.tolist(),
            "seeds": list(seeds),
            "travel_rms_m": max(r["travel_rms_m"] for r in per_seed),
            "travel_rms_mean_m": float(np.mean([r["travel_rms_m"] for r in per_seed])),
            "travel_peak_m": max(r["travel_peak_m"] for r in per_seed),
            "end_stop_hits": int(sum(r["end_stop_hits"] for r in per_seed)),
            "max_force_n": max(r["max_force_n"] for r in per_seed),
            "static_sag_m": sag["sag_m"] if self.lim.static_sag_m is not None else None,
            "metrics_mean": {m: float(np.mean([r["metrics"][m] for r in per_seed])) for m in OBJECTIVES},
            "diverged": diverged,
            "warnings": _seed_findings(per_seed, seeds),
        }
        if diverged:
            p["objective"] = math.inf
        p["violation"] = _violation(p, self.lim)
        p["feasible"] = p["violation"] == 0.0
        return p

    def __call__(self, us: Sequence[Sequence[float]], stage: str) -> list[dict[str, Any]]:
        """Evaluate unit-box points (cached); _Budget when new ones would exceed the budget."""
        keys = [np.asarray(u, dtype=float).round(12).tobytes() for u in us]
        new: list[int] = []
        for i, k in enumerate(keys):
            if k not in self._cache and all(keys[j] != k for j in new):
                new.append(i)
        counted = sum(1 for p in self.points if p["stage"] != "start")
        if counted + len(new) > self.budget:
            raise _Budget
        if new:
            xs = [[s.x_of(u) for s, u in zip(self.specs, us[i], strict=True)] for i in new]
            raw = self.simulate(xs, self.seeds)
            for i, x, r in zip(new, xs, raw, strict=True):
                p = self.summarise(x, r, self.seeds)
                p["index"], p["stage"], p["u"] = len(self.points), stage, [float(v) for v in us[i]]
                self._cache[keys[i]] = p["index"]
                self.points.append(p)
        return [self.points[self._cache[k]] for k in keys]


#: What COBYLA sees for the objective and the constraints of a design whose run diverged.
_HUGE = 1e30


def _cobyla(ev: _Evaluator, u0: np.ndarray, f_ref: float, rhobeg: float, tol: float) -> dict[str, Any]:
    """Local constrained refinement on the unit box (scipy's COBYLA: linear models of objective and
    constraints, trust region ρ from ``rhobeg`` to ``tol``); stops when the budget is spent."""
    from scipy.optimize import Bounds, NonlinearConstraint, minimize

    lim = ev.lim
    n = len(ev.specs)

    def point(u: np.ndarray) -> dict[str, Any]:
        return ev([np.clip(u, 0.0, 1.0)], "local")[0]

    def cons(u: np.ndarray) -> np.ndarray:
        p = point(u)
        g = [1.0 - p["travel_rms_m"] / lim.travel_rms_m, 1.0 - p["travel_peak_m"] / lim.travel_peak_m]
        if lim.force_n is not None:
            g.append(1.0 - p["max_force_n"] / lim.force_n)
        if lim.static_sag_m is not None:
            g.append(1.0 - (p["static_sag_m"] or 0.0) / lim.static_sag_m)
        # a diverged design: a large finite violation (COBYLA's linear models need numbers)
        return np.nan_to_num(np.asarray(g, dtype=float), nan=-_HUGE, posinf=_HUGE, neginf=-_HUGE)

    def objective(u: np.ndarray) -> float:
        v = point(u)["objective"] / f_ref
        return v if math.isfinite(v) else _HUGE

    before = len(ev.points)
    status = "converged"
    try:
        r = minimize(objective, u0, method="COBYLA",
                     bounds=Bounds(np.zeros(n), np.ones(n)),
                     constraints=[NonlinearConstraint(cons, 0.0, np.inf)],
                     options={"rhobeg": rhobeg, "tol": tol, "maxiter": max(ev.budget * 4, 10)})
        status = f"{'converged' if r.success else 'stopped'}: {r.message}"
    except _Budget:
        status = "budget spent"
    return {"method": "COBYLA (scipy.optimize, unit box, objective / start objective)",
            "rhobeg": rhobeg, "tol": tol, "evaluations": len(ev.points) - before, "status": status}


def _margins(p: Mapping[str, Any], lim: Limits) -> dict[str, dict[str, float]]:
    rows = {
        "travel_rms_m": (p["travel_rms_m"], lim.travel_rms_m),
        "travel_peak_m": (p["travel_peak_m"], lim.travel_peak_m),
        "end_stop_hits": (float(p["end_stop_hits"]), 0.0),
    }
    if lim.force_n is not None:
        rows["max_force_n"] = (p["max_force_n"], lim.force_n)
    if lim.static_sag_m is not None and p.get("static_sag_m") is not None:
        rows["static_sag_m"] = (p["static_sag_m"], lim.static_sag_m)
    out = {}
    for k, (v, L) in rows.items():
        out[k] = {"value": float(v), "limit": float(L), "margin": float(L - v),
                  "margin_pct": 100.0 * (L - v) / L if L > 0 else (0.0 if v == 0 else -math.inf),
                  "met": bool(v <= L)}
    return out


def _gain_pct(f0: float, f1: float) -> float:
    """Reduction (baseline − new)/baseline [%]."""
    return 100.0 * (f0 - f1) / f0 if f0 else math.nan


def optimize(
    cfg: Config,
    specs: Sequence[DesignSpec],
    *,
    objective: str = "a_w",
    limits: Limits | None = None,
    seeds: int = 3,
    validate_seeds: int = 3,
    budget: int = 40,
    doe: int | None = None,
    seed: int = 0,
    tol: float = 2e-3,
    workers: int = 1,
    dask: Any = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Search ``specs`` for the design minimising ``objective`` under ``limits``; validate out of sample.

    Parameters
    ----------
    cfg
        Base configuration (model, seat, run length, rig); its values of the parameters are the start design.
    specs
        Searched parameters (:func:`design_specs`).
    objective
        A key of :data:`OBJECTIVES`; its mean over the seeds is minimised.
    limits
        Constraints (:func:`default_limits` of ``cfg`` if omitted).
    seeds
        Terrain seeds run.seed + 0 … N−1 per design (a rig's floor does not depend on the seed: one run).
    validate_seeds
        Out-of-sample seeds run.seed + N … N+M−1 on which the start and the optimum are re-run (0: none).
    budget
        Designs evaluated by the search (the start design and the validation come on top).
    doe
        Designs of the Latin-hypercube stage (default: half the budget, at least 2·n + 1, at most budget − 1).
    seed
        Seed of the Latin hypercube (the whole search is deterministic for it).
    tol
        Final trust-region radius of the local stage, in units of each parameter's range.
    workers, dask
        Local processes or a Dask scheduler (:func:`compactor_ros.study.runner.run_tasks`).
    progress
        Progress bar on stderr.

    Returns
    -------
    dict
        JSON-able report (docs/optimize.md): ``optimum``, ``start``, ``margins``, ``gain_pct``,
        ``validation``, ``points`` (every evaluated design), ``pareto`` (indices), ``stages``, ...
    """
    t0 = time.perf_counter()
    _check_options(objective, seeds, validate_seeds, budget, seed, tol)
    n = len(specs)
    lim = limits if limits is not None else default_limits(cfg)
    if lim.static_sag_m is not None and not _sag_active(specs):
        from dataclasses import replace

        lim = replace(lim, static_sag_m=None)  # no searched key changes it: the run checks still report it
    n_doe = doe if doe is not None else min(budget - 1, max(2 * n + 1, budget // 2))
    if isinstance(n_doe, bool) or not isinstance(n_doe, int) or not 1 <= n_doe <= budget:
        raise ConfigError(f"--doe: must be an integer in [1, --budget = {budget}], got {n_doe!r}")
    rig = str(cfg.get("rig.kind")) != "none"
    s0 = int(cfg.get("run.seed"))
    opt_seeds = [s0] if rig else [s0 + i for i in range(seeds)]
    val_seeds = [] if rig else [s0 + seeds + j for j in range(validate_seeds)]
    bar = _SharedBar((1 + budget) * len(opt_seeds) + 2 * len(val_seeds), "optimize", enabled=progress)
    if dask is None and workers > 1:
        warm_jit([cfg])
    ev = _Evaluator(cfg, specs, objective, opt_seeds, lim, budget, workers, dask, bar)
    try:
        start, opt, stages = _search(ev, specs, opt_seeds, n_doe, budget, seed, tol)
        validation = _validate(ev, specs, start, opt, val_seeds, lim) if val_seeds else None
    finally:
        bar.end()
    res = _report(cfg, specs, objective, lim, ev, start, opt)
    res.update(validation=validation, stages=stages, seeds=opt_seeds, budget=budget,
               wall_s=time.perf_counter() - t0)
    found = design_findings(res, specs, lim)
    res.update(warnings=[f.to_dict() for f in found], valid=not any(f.severity == "invalid" for f in found))
    return {k: res[k] for k in _REPORT_KEYS}


#: The report's keys in order (docs/optimize.md).
_REPORT_KEYS = ("objective", "objective_unit", "objective_description", "model", "seat", "rig",
                "duration_s", "warmup_s", "params", "limits", "seeds", "budget", "start", "optimum",
                "feasible", "margins", "start_margins", "gain_pct", "validation", "points", "pareto",
                "stages", "evaluations", "runs", "config_source", "config_digest", "warnings", "valid",
                "wall_s")


def _search(ev: _Evaluator, specs: Sequence[DesignSpec], opt_seeds: Sequence[int], n_doe: int, budget: int,
            seed: int, tol: float) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The start design, the Latin-hypercube stage, then COBYLA from its best design while the budget
    lasts; returns the start, the optimum and the stages' record."""
    n = len(specs)
    stages: dict[str, Any] = {}
    start = _start_design(ev, specs, opt_seeds)
    lhs = qmc.LatinHypercube(d=n, seed=seed).random(n_doe)
    ev(list(lhs), "doe")
    best = min(ev.points, key=_rank)
    stages["doe"] = {"method": "Latin hypercube (scipy.stats.qmc)", "designs": n_doe, "seed": seed,
                     "best_index": best["index"]}
    if budget > n_doe:
        f_ref = start["objective"] if start["objective"] > 0 else 1.0
        u0 = np.clip(np.asarray(best["u"], dtype=float), 0.0, 1.0)
        stages["local"] = _cobyla(ev, u0, f_ref, rhobeg=0.25 if n_doe < 4 else 0.15, tol=tol)
    return start, min(ev.points, key=_rank), stages


def _report(cfg: Config, specs: Sequence[DesignSpec], objective: str, lim: Limits, ev: _Evaluator,
            start: dict[str, Any], opt: dict[str, Any]) -> dict[str, Any]:
    """The search's outcome: objective, problem, parameters with their optimum, limits, start and optimum
    with their margins, the gain, every point and the Pareto front."""
    rig = str(cfg.get("rig.kind")) != "none"
    unit, desc = OBJECTIVES[objective]
    return {
        "objective": objective, "objective_unit": unit, "objective_description": desc,
        "model": "rig" if rig else str(cfg.get("run.model")), "seat": str(cfg.get("run.seat")),
        "rig": str(cfg.get("rig.kind")) if rig else None,
        "duration_s": float(cfg.get("run.duration_s")), "warmup_s": float(cfg.get("run.warmup_s")),
        "params": [{"key": s.key, "unit": s.unit, "tag": s.tag, "lo": s.lo, "hi": s.hi, "start": s.start,
                    "declared_range": list(s.declared) if s.declared else None,
                    "optimum": opt["x"][s.key]} for s in specs],
        "limits": {"travel_rms_m": lim.travel_rms_m, "travel_peak_m": lim.travel_peak_m, "end_stop_hits": 0,
                   "force_n": lim.force_n, "static_sag_m": lim.static_sag_m, "sources": lim.sources},
        "start": start, "optimum": opt, "feasible": opt["feasible"],
        "margins": _margins(opt, lim), "start_margins": _margins(start, lim),
        "gain_pct": _gain_pct(start["objective"], opt["objective"]),
        "points": ev.points, "pareto": _pareto_indices(ev.points, lim),
        "evaluations": len(ev.points) - 1, "runs": ev.runs,
        "config_source": cfg.source, "config_digest": cfg.digest(),
    }


def _check_options(objective: str, seeds: int, validate_seeds: int, budget: int, seed: int, tol: float
                   ) -> None:
    """One-line errors for an unknown objective and out-of-range counts, seed or tolerance."""
    if objective not in OBJECTIVES:
        raise ConfigError(f"--objective: {objective!r} is not one of {', '.join(OBJECTIVES)}")
    for name, v, lo in (("--seeds", seeds, 1), ("--validate-seeds", validate_seeds, 0),
                        ("--budget", budget, 2)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{name}: must be an integer >= {lo}, got {v!r}")
    if not 0 <= seed < 2**32:
        raise ConfigError(f"--seed: must be an integer in [0, 2**32), got {seed}")
    if not (0 < tol < 0.5):
        raise ConfigError(f"--tol: must be in (0, 0.5), got {tol}")


def _start_design(ev: _Evaluator, specs: Sequence[DesignSpec], seeds: Sequence[int]) -> dict[str, Any]:
    """The start design at its configuration values (also outside a narrowed box): the gain's reference,
    point 0 (and the search's cache entry when it lies inside the box)."""
    u_start = np.array([s.u_of(s.start) for s in specs])
    start_raw = ev.simulate([[s.start for s in specs]], seeds)[0]
    start = ev.summarise([s.start for s in specs], start_raw, seeds)
    start.update(index=0, stage="start", u=u_start.tolist())
    ev.points.append(start)
    if np.all((u_start >= 0) & (u_start <= 1)):
        ev._cache[np.asarray(u_start, float).round(12).tobytes()] = 0
    return start


def _validate(ev: _Evaluator, specs: Sequence[DesignSpec], start: dict[str, Any], opt: dict[str, Any],
              val_seeds: Sequence[int], lim: Limits) -> dict[str, Any]:
    """The start and the optimum re-run on the out-of-sample seeds: how much of the gain survives."""
    raw = ev.simulate([[s.start for s in specs], [opt["x"][s.key] for s in specs]], val_seeds)
    vs = ev.summarise([s.start for s in specs], raw[0], val_seeds)
    vo = ev.summarise([opt["x"][s.key] for s in specs], raw[1], val_seeds)
    g_in = _gain_pct(start["objective"], opt["objective"])
    g_out = _gain_pct(vs["objective"], vo["objective"])
    return {
        "seeds": val_seeds,
        "start": vs, "optimum": vo,
        "gain_pct": g_out,
        "gain_surviving_pct": 100.0 * g_out / g_in if g_in and math.isfinite(g_in) and g_in > 0
        else None,
        "margins": _margins(vo, lim),
        "feasible": vo["feasible"],
    }


def _pareto_indices(points: Sequence[dict[str, Any]], lim: Limits) -> list[int]:
    """Point indices of the objective / travel r.m.s. Pareto front among the designs that meet the other
    constraints (no end-stop hit, peak travel, force)."""
    others_ok = [p for p in points if p["end_stop_hits"] == 0 and p["travel_peak_m"] <= lim.travel_peak_m
                 and (lim.force_n is None or p["max_force_n"] <= lim.force_n)
                 and (lim.static_sag_m is None or (p.get("static_sag_m") or 0.0) <= lim.static_sag_m)
                 and not p.get("diverged")]
    return [others_ok[i]["index"] for i in pareto_front([p["objective"] for p in others_ok],
                                                        [p["travel_rms_m"] for p in others_ok])]


def design_findings(res: Mapping[str, Any], specs: Sequence[DesignSpec], lim: Limits) -> list[Finding]:
    """The findings of a search (docs/validity.md): the optimum's run findings (over its seeds),
    OPTIMUM_AT_BOUND per parameter within :data:`BOUND_FRACTION` of a bound of its searched range,
    DESIGN_INFEASIBLE when no evaluated design meets every constraint (invalid) or the optimum fails one on
    the validation seeds (warning), STATIC_SAG (invalid) when the optimum's static deflection exceeds the
    limit."""
    opt = res["optimum"]
    out: list[Finding] = findings_from(opt.get("warnings") or ())  # each with the seeds it fired on
    for s in specs:
        x = float(opt["x"][s.key])
        for side, b in bound_sides(x, s.lo, s.hi):
            declared = s.declared is not None and b == s.declared[0 if side == "lower" else 1]
            how = (f"its declared range in config/compactor.yaml ends there ({s.declared[0]:g} .. "
                   f"{s.declared[1]:g}): the optimum lies past what the configuration calls plausible"
                   if declared else f"widen it with --range {s.key}=LO:HI")
            out.append(finding(
                "OPTIMUM_AT_BOUND",
                f"{s.key} = {x:.6g} {s.unit} is on the {side} bound {b:g} of its searched range "
                f"[{s.lo:g}, {s.hi:g}] (within {100 * BOUND_FRACTION:g} % of the range): the true "
                f"optimum may lie beyond it; {how}", value=x, limit=b, unit=s.unit or None, source=s.key,
                clause="product rule: optimum inside its range", bound=side))
    if lim.static_sag_m is not None and opt.get("static_sag_m") is not None \
            and opt["static_sag_m"] > lim.static_sag_m:
        out.append(finding(
            "STATIC_SAG", f"the optimum's static deflection {1e3 * opt['static_sag_m']:.0f} mm exceeds the "
            f"limit {1e3 * lim.static_sag_m:.0f} mm ({lim.sources.get('static_sag_m', '')})",
            value=opt["static_sag_m"], limit=lim.static_sag_m, unit="m", source="design",
            clause="product rule: static deflection <= seat.end_stop.clearance"))
    if not res["feasible"]:
        bad = [k for k, m in res["margins"].items() if not m["met"]]
        out.append(finding(
            "DESIGN_INFEASIBLE", "no evaluated design meets every constraint; the least-violating one is "
            f"reported (violated at it: {', '.join(bad) or 'the run diverged'})", source="design",
            clause="docs/optimize.md constraints"))
    v = res.get("validation")
    if v and not v["feasible"]:
        bad = [k for k, m in v["margins"].items() if not m["met"]]
        out.append(finding(
            "DESIGN_INFEASIBLE", f"the optimum violates {', '.join(bad)} on the validation seeds "
            f"{v['seeds']}: a design on a limit for the search's roads is not one for every road",
            severity="warning", source="validation", clause="docs/optimize.md constraints"))
    return merge(out)


# --- outputs ----------------------------------------------------------------------------------------------

def optimum_yaml(cfg: Config, res: Mapping[str, Any]) -> str:
    """An overrides YAML for ``--config``: the base configuration's own changes (run settings excluded) and
    the optimum, with where each value comes from."""
    import yaml

    opt = {p["key"]: p for p in res["params"]}
    values: dict[str, Any] = {}
    for key, p in cfg.params.items():
        v = cfg.get(key)
        if p.tag != "run" and not key.startswith("run.") and v != p.default and key not in opt:
            values[key] = v
    for key, p in opt.items():
        values[key] = float(p["optimum"])
    tree = nest({key: values[key] for key in sorted(values)})
    m = res["margins"]
    lines = [
        f"# Seat design found by `compactor optimize` (docs/optimize.md): minimum mean {res['objective']} "
        f"over seeds {res['seeds']}, {res['model']} model, seat {res['seat']}.",
        f"# {res['objective']}: {res['start']['objective']:.6g} -> {res['optimum']['objective']:.6g} "
        f"{res['objective_unit']} ({res['gain_pct']:.1f} % lower); feasible: {res['feasible']}.",
        f"# travel r.m.s. {m['travel_rms_m']['value']:.4g} m (limit {m['travel_rms_m']['limit']:.4g}), peak "
        f"{m['travel_peak_m']['value']:.4g} m (limit {m['travel_peak_m']['limit']:.4g}), end-stop hits "
        f"{m['end_stop_hits']['value']:.0f}.",
    ]
    for key, p in opt.items():
        lines.append(f"# {key}: {p['start']:g} -> {p['optimum']:.6g} {p['unit']} (searched in "
                     f"[{p['lo']:g}, {p['hi']:g}])")
    others = [k for k in values if k not in opt]
    if others:
        lines.append(f"# from the base configuration ({res.get('config_source')}): {', '.join(others)}")
    return "\n".join(lines) + "\n" + yaml.safe_dump(tree, sort_keys=True, default_flow_style=False)

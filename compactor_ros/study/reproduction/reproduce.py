"""``compactor reproduce``: run every case the paper reports and compare with its numbers.

Case list (docs/reproduction.md; the paper's values in :mod:`.paper` are only printed
beside ours):

* **models** — passive seat on the 1-D, 2-D and 3-D models × terrain seeds (Table 6, Fig 8c, §4.2);
* **seats** — the four seats on the 3-D model × seeds, ideal actuator, plus SAC and SAC+NSS with the
  semi-active (dissipative) actuator (Table 8, Fig 11b, §4.4); the NSS case is also the experiment check
  (§4.3);
* **fig12a / fig12b** — the four seats vs driver mass 60–110 kg and vs speed 1–6 km/h (§4.5);
* **sensitivity** — one-at-a-time: every ``estimate`` parameter of the config that has a stated ``range``
  (or a choice) is set to each end of it (or to its other choices), for the headline seats.

Nothing is calibrated: the runs use the configuration as given (defaults + ``--config`` + ``--set``); the
report lists every value that differs from the defaults and says whether it is an ``estimate`` inside its
range (the only admissible calibration, docs/calibration.md). Metrics come from
:func:`compactor_ros.comfort.evaluate` on the recorded seat acceleration: ``a_rms`` is the paper's plain
r.m.s. (eq 23, the primary comparison), ``a_w`` the ISO 2631-1 W_k-weighted value. PSDs are of the raw
(unweighted) seat acceleration, Welch/Hann as configured (docs/comfort.md, Welch PSD).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from compactor_ros.config import Config, load_config
from compactor_ros.errors import CompactorError
from compactor_ros.study.reproduction.analysis import analyse, side_by_side
from compactor_ros.study.reproduction.cases import PSD_FMAX, Case, Plan, base_config, build_cases
from compactor_ros.study.reproduction.report import figure_refs, report_dir, write_report
from compactor_ros.study.reproduction.variants import (
    TOLERANCE_PP,
    outcome,
    reading_jobs,
    reading_rows,
    variant_rows,
    verdict,
)
from compactor_ros.study.runner import Progress, RunError, _worker_signals, run_configs

__all__ = ["FITTED_TAG", "PlanRuns", "compare", "controller_readings", "fitted_quantities", "profile_label",
           "reproduce", "reproduce_sets", "run_plans", "write_reports"]

#: Comment line of a config written by ``compactor calibrate --out``: the model/seat/metric it was fitted to.
FITTED_TAG = "# fitted-quantities:"


def fitted_quantities(path: str | Path) -> set[tuple[str, str, str]]:
    """The (model, seat, metric) quantities a calibrated config was fitted to (empty if it is not one)."""
    try:
        text = Path(path).read_text()
    except OSError:
        return set()
    out: set[tuple[str, str, str]] = set()
    for line in text.splitlines():
        if line.startswith(FITTED_TAG):
            for item in line[len(FITTED_TAG):].split(","):
                parts = item.strip().split("/")
                if len(parts) == 3:
                    out.add((parts[0], parts[1], parts[2]))
    return out


def profile_label(cfg: Config) -> str:
    """Column name of a parameter set: 'default' for the packaged defaults, else its file's stem."""
    from compactor_ros.config import default_config_path

    src = Path(cfg.source)
    return "default" if src.resolve() == default_config_path().resolve() else src.stem

def controller_readings(cfg: Config, plan: Plan, *, workers: int = 1, dask: str | Any | None = None,
                        progress: bool = False) -> dict[str, Any]:
    """The Fuzzy-PID readings the text admits (variants.py) at the plan's run length and seeds, on its
    seat model: rows, the computed verdict and the tolerance it used."""
    rows = variant_rows(base_config(cfg, plan), seeds=plan.seeds, workers=workers, model=plan.seat_model,
                        dask=dask, progress=progress)
    return _readings(rows, plan)


def _readings(rows: list[dict[str, Any]], plan: Plan) -> dict[str, Any]:
    return {"rows": rows, "verdict": verdict(rows), "tolerance_pp": TOLERANCE_PP, "model": plan.seat_model}


@dataclass(frozen=True)
class PlanRuns:
    """Every run of the plan for one or more parameter sets, made in one pass (:func:`run_plans`).

    Attributes
    ----------
    results
        Config digest → the run's result (:func:`compactor_ros.study.runner.run_sim_task`) or
        :class:`~compactor_ros.study.runner.RunError`.
    wall_s
        Wall time of the pass [s].
    """

    results: dict[str, Any]
    wall_s: float


def _plan_configs(cfg: Config, plan: Plan) -> tuple[list[Case], list[tuple[str, str, int]], list[Config]]:
    """The cases of one parameter set and, with ``plan.readings``, the controller readings' jobs and
    configurations (variants.reading_jobs)."""
    cases = build_cases(cfg, plan)
    if not plan.readings:
        return cases, [], []
    jobs, cfgs = reading_jobs(base_config(cfg, plan), seeds=plan.seeds, model=plan.seat_model)
    return cases, jobs, cfgs


def run_plans(cfgs: Sequence[Config], plan: Plan, *, workers: int = 1, dask: str | Any | None = None,
              progress: bool = False) -> PlanRuns:
    """Run the plan's cases and controller readings of every parameter set in ``cfgs`` in one pass.

    One :func:`~compactor_ros.study.runner.run_configs` call: one pool, longest runs first over all sets
    (no idle worker at the end of each set's batch), and a configuration shared by the cases and the
    readings runs once. A run that ends in a CompactorError does not stop the others (a reading whose
    controller diverges is a result of the readings column; a failed case is raised by :func:`reproduce`).
    """
    all_cfgs: list[Config] = []
    fmax: list[float] = []
    for cfg in cfgs:
        cases, _, rcfgs = _plan_configs(cfg, plan)
        all_cfgs += [c.cfg for c in cases] + rcfgs
        fmax += [PSD_FMAX if c.psd else 0.0 for c in cases] + [0.0] * len(rcfgs)
    digests = [c.digest() for c in all_cfgs]
    bar = Progress(len(set(digests)), "reproduce", enabled=progress)
    t0 = time.perf_counter()
    res = run_configs(all_cfgs, workers=workers, dask=dask, progress=bar, psd_fmax=fmax, errors=True)
    return PlanRuns(dict(zip(digests, res, strict=True)), time.perf_counter() - t0)


def compare(cfg: Config, plan: Plan, runs: PlanRuns, *,
            compare_with: Sequence[tuple[str, dict[str, Any]]] = (), label: str = "base",
            fitted: dict[str, set[tuple[str, str, str]]] | None = None,
            workers: int | str = 1) -> tuple[dict[str, Any], list[Case], list[dict[str, Any]]]:
    """The comparison of one parameter set from finished runs: (comparison, cases, their results).

    ``wall_s`` of the comparison is the runs' pass plus this set's analysis. A case whose run failed raises
    that run's error.
    """
    t0 = time.perf_counter()
    cases, jobs, rcfgs = _plan_configs(cfg, plan)
    results = [runs.results[c.cfg.digest()] for c in cases]
    for r in results:
        if isinstance(r, RunError):
            raise r.error if r.error is not None else CompactorError(r.message)
    comp = analyse(cfg, plan, cases, results)
    if plan.readings:
        comp["controller_readings"] = _readings(reading_rows(jobs, [outcome(runs.results[c.digest()])
                                                                    for c in rcfgs]), plan)
    uniq = {c.cfg.digest(): c for c in cases}
    comp.update({
        "wall_s": runs.wall_s + time.perf_counter() - t0, "n_runs": len(cases), "n_unique": len(uniq),
        "workers": workers,
        "sim_seconds": float(sum(float(c.cfg.get("run.duration_s")) + float(c.cfg.get("run.warmup_s"))
                                 for c in uniq.values())),
    })
    if compare_with:
        comp["side_by_side"] = side_by_side([comp, *(c for _, c in compare_with)],
                                            [label, *(lab for lab, _ in compare_with)], fitted)
    return comp, cases, results


def reproduce(
    cfg: Config | None = None,
    plan: Plan | None = None,
    *,
    out: str | Path | None = "reproduction",
    workers: int = 1,
    dask: str | Any | None = None,
    progress: bool = False,
    figures: bool = True,
    compare_with: Sequence[tuple[str, dict[str, Any]]] = (),
    label: str = "base",
    fitted: dict[str, set[tuple[str, str, str]]] | None = None,
    runs: PlanRuns | None = None,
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
        (label, finished reproduction) of other parameter sets (e.g. config/paper.yaml and
        config/calibrated.yaml): the report gets a side-by-side section (:func:`side_by_side`).
    label
        Column name of this parameter set in that section.
    fitted
        label → (model, seat, metric) quantities a calibrated set was fitted to (:func:`fitted_quantities`):
        those rows are in-sample for it, all others out of sample.
    runs
        The runs already made (:func:`run_plans` of this and other sets); omitted: made here.

    Returns
    -------
    dict
        The comparison (the content of reproduction.json), with ``paths`` of the files written.
    """
    cfg = cfg if cfg is not None else load_config()
    plan = plan if plan is not None else Plan()
    if runs is None:
        runs = run_plans([cfg], plan, workers=workers, dask=dask, progress=progress)
    comp, cases, results = compare(cfg, plan, runs, compare_with=compare_with, label=label, fitted=fitted,
                                   workers=_workers_label(workers, dask))
    if out is not None:
        comp["paths"] = write_report(out, comp, cases, results, figures=figures)
    return comp


def _workers_label(workers: int, dask: str | Any | None) -> int | str:
    return workers if dask is None else f"dask {dask if isinstance(dask, str) else 'cluster'}"


def reproduce_sets(
    cfg: Config,
    others: Sequence[tuple[str, Config, str | Path]],
    plan: Plan,
    *,
    out: str | Path = "reproduction",
    workers: int = 1,
    dask: str | Any | None = None,
    progress: bool = False,
    figures: bool = True,
    label: str = "base",
    fitted: dict[str, set[tuple[str, str, str]]] | None = None,
) -> tuple[dict[str, Any], list[tuple[str, dict[str, Any]]]]:
    """``compactor reproduce`` of a base set side by side with ``others`` ((label, config, output directory)).

    The same comparisons and files as :func:`reproduce` of every other set, then of the base with
    ``compare_with`` those, but the runs of all sets are made in one pass (:func:`run_plans`) and the
    reports (figures) are written in parallel, in up to ``workers`` processes. Returns the base's
    comparison and the others' (label, comparison), each with its ``paths``.
    """
    runs = run_plans([c for _, c, _ in others] + [cfg], plan, workers=workers, dask=dask, progress=progress)
    wl = _workers_label(workers, dask)
    done: list[tuple[str, dict[str, Any]]] = []
    jobs: list[tuple[str | Path, dict[str, Any], list[Case], list[dict[str, Any]]]] = []
    for lab, other, where in others:
        comp, cases, results = compare(other, plan, runs, label=lab, workers=wl)
        done.append((lab, comp))
        jobs.append((where, comp, cases, results))
    comp, cases, results = compare(cfg, plan, runs, compare_with=done, label=label, fitted=fitted, workers=wl)
    jobs.append((out, comp, cases, results))
    for (_, c, _, _), paths in zip(jobs, write_reports(jobs, figures=figures, workers=workers), strict=True):
        c["paths"] = paths
    return comp, done


#: The reports :func:`write_reports` hands to forked processes (inherited, not pickled: a Config does not
#: pickle).
_REPORT_JOBS: list[tuple[Any, ...]] = []


def _draw_job(i: int, part: str) -> dict[str, str]:
    from compactor_ros.plots.reproduction import figures as draw

    out, comp, cases, results = _REPORT_JOBS[i]
    return draw(Path(out), comp, cases, results, figure_refs(), parts=(part,))


def write_reports(jobs: Sequence[tuple[str | Path, dict[str, Any], list[Case], list[dict[str, Any]]]], *,
                  figures: bool = True, workers: int = 1) -> list[dict[str, str]]:
    """:func:`write_report` of every (out, comparison, cases, results); the figures drawn in up to
    ``workers`` forked processes (Linux; elsewhere, or with one worker, here one after the other), one
    figure part of one report per task, costliest first (a whole report per task left a worker idle
    behind the last one). Returns the paths."""
    import multiprocessing
    import sys

    n = max(int(workers), 1)
    if not figures or n <= 1 or not sys.platform.startswith("linux"):
        return [write_report(o, c, cs, rs, figures=figures) for o, c, cs, rs in jobs]
    from concurrent.futures import ProcessPoolExecutor

    from compactor_ros.plots.reproduction import COSTLIEST_FIRST, PARTS  # matplotlib once, before the fork

    for o, *_ in jobs:
        report_dir(o)
    tasks = [(i, part) for part in COSTLIEST_FIRST for i in range(len(jobs))]
    _REPORT_JOBS[:] = list(jobs)
    try:
        fork = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=min(n, len(tasks)), mp_context=fork,
                                 initializer=_worker_signals) as ex:
            futs = {t: ex.submit(_draw_job, *t) for t in tasks}
            drawn = [{k: v for part in PARTS for k, v in futs[(i, part)].result().items()}
                     for i in range(len(jobs))]
    finally:
        _REPORT_JOBS.clear()
    return [write_report(o, c, cs, rs, drawn=d) for (o, c, cs, rs), d in zip(jobs, drawn, strict=True)]

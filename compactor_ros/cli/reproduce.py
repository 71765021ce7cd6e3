"""``compactor reproduce``: run every case the paper reports; write reproduction/REPORT.md, JSON, figures.

The paper's numbers are only compared with, never fed into the model (compactor_ros/study/paper.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.jsonutil import json_safe
from compactor_ros.study.cases import Plan, with_plan_overrides
from compactor_ros.study.reproduce import reproduce
from compactor_ros.study.runner import default_workers

__all__ = ["add_parser", "main"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``compactor reproduce``."""
    p = subparsers.add_parser(
        "reproduce", help="run every case the paper reports and compare (REPORT.md, JSON, figures)",
        description="Run the paper's cases (Table 6/Fig 8c, Table 8/Fig 11b, the experiment check, "
                    "Fig 12a/b) plus a one-at-a-time sensitivity study of the estimated parameters, and "
                    "write "
                    "REPORT.md, reproduction.json, runs.json and PNG figures.")
    p.add_argument("--out", default="reproduction", metavar="DIR", help="output directory (reproduction/)")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON on stdout")
    p.add_argument("--quick", action="store_true", help="shorter runs (20 s) and coarser grids, for tests")
    p.add_argument("--workers", type=int, metavar="K", help="local worker processes (default: CPU count)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    p.add_argument("--seeds", type=int, metavar="N", help="terrain seeds for the Table 6/8 cases (3)")
    p.add_argument("--duration", type=float, metavar="S", help="recorded interval per run [s]")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the one-at-a-time sensitivity runs")
    p.add_argument("--no-figures", action="store_true", help="write no PNG figures")
    p.add_argument("--config", metavar="FILE", help="user YAML over config/compactor.yaml")
    p.add_argument("--calibrated", metavar="FILE",
                   help="also run the whole plan with this user config (e.g. config/calibrated.yaml, with "
                        "the same --set overrides) and report both parameter sets side by side; its own "
                        "full report goes to DIR/calibrated/")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter (repeatable; the report lists every change)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    """Entry point of ``compactor reproduce``."""
    cfg = load_config(args.config, args.sets)
    plan = Plan.quick() if args.quick else Plan()
    if args.seeds is not None and args.seeds < 1:
        raise ConfigError(f"--seeds: must be a positive integer, got {args.seeds}")
    plan = with_plan_overrides(plan, seeds=args.seeds, duration_s=args.duration,
                               sensitivity=() if args.no_sensitivity else None)
    workers = args.workers if args.workers is not None else default_workers()
    if workers < 1:
        raise ConfigError(f"--workers: must be a positive integer, got {workers}")
    other = None
    if args.calibrated:
        cal = load_config(args.calibrated, args.sets)
        other = reproduce(cal, plan, out=Path(args.out) / "calibrated", workers=workers, dask=args.dask,
                          progress=not args.no_progress, figures=not args.no_figures)
    comp = reproduce(cfg, plan, out=args.out, workers=workers, dask=args.dask,
                     progress=not args.no_progress, figures=not args.no_figures, compare_with=other)
    if args.json:
        print(json.dumps(json_safe(comp), indent=1, allow_nan=False))
    else:
        held = sum(1 for o in comp["orderings"].values() if o["holds"])
        print(f"wrote {comp['paths']['report']} ({comp['n_runs']} runs, {comp['n_unique']} distinct, "
              f"{comp['wall_s']:.1f} s); paper orderings holding here: {held}/{len(comp['orderings'])}")
        for o in comp["orderings"].values():
            print(f"  {'holds' if o['holds'] else 'FAILS'}: {o['claim']} ({o['source']})")
        if other is not None:
            sbs = comp["side_by_side"]
            print(f"calibrated set ({args.calibrated}): {other['paths']['report']}; orderings holding "
                  f"{sbs['held']['calibrated']}/{sbs['n_orderings']} (base {sbs['held']['base']})")
    sys.stdout.flush()
    return 0

"""``compactor calibrate``: fit ``estimate`` parameters inside their ranges to targets or to a recorded bag.

Module level imports no numerics (the command's function imports them).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from compactor_ros.cli._args import add_config_args, check_output_path, load_cli_config
from compactor_ros.errors import ConfigError
from compactor_ros.validity import STRICT_EXIT, exit_code, findings_lines

__all__ = ["add_parser", "main"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``compactor calibrate``."""
    p = subparsers.add_parser(
        "calibrate",
        help="fit estimated parameters to target metrics or to a recorded bag (system id)",
        description="Fit parameters tagged 'estimate' inside their documented ranges: either to target "
        "metrics of named cases (--targets FILE.yaml, e.g. config/targets/paper.yaml) or, by "
        "system identification, to a bag with seat and cab-floor IMUs (--bag BAG: the recorded "
        "floor drives the seat rig) or to a CSV of time, seat and floor acceleration (--csv FILE; "
        "a CSV given to --bag is recognised by its content too). Differential evolution then a bounded "
        "least-squares "
        "polish; deterministic for --seed. Writes a Markdown + PNG report (--report DIR) and "
        "optionally a config YAML (--out) that --config loads.",
    )
    _add_sources(p)
    _add_scope(p)
    _add_record_options(p)
    _add_search(p)
    _add_outputs(p)
    add_config_args(p)
    p.set_defaults(func=main)
    return p


def _add_sources(p: argparse.ArgumentParser) -> None:
    """The record or targets to fit: --targets, --bag or --csv (one of them)."""
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--targets", metavar="FILE", help="targets YAML (cases, metrics, values, weights)")
    src.add_argument(
        "--bag", metavar="BAG", help="rosbag2 with seat and cab-floor IMUs (system identification)"
    )
    src.add_argument(
        "--csv",
        metavar="FILE",
        help="CSV with a time [s], a seat and a floor acceleration column [m/s²] (system identification; "
        "as compactor analyze reads it)",
    )


def _add_scope(p: argparse.ArgumentParser) -> None:
    """What is fitted and where it runs: --params, --seeds, --workers/--dask."""
    p.add_argument(
        "--params",
        required=True,
        metavar="KEY[,KEY...]",
        help="comma list of 'estimate' parameters to fit (bounds = their config ranges)",
    )
    p.add_argument(
        "--seeds",
        type=int,
        metavar="N",
        help="terrain seeds per case (targets mode; default: the file's 'seeds')",
    )
    par = p.add_mutually_exclusive_group()
    par.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: CPU count)")
    par.add_argument("--dask", metavar="ADDR", help="run the simulations on this Dask scheduler")


def _add_record_options(p: argparse.ArgumentParser) -> None:
    """Bag mode's topics and seat, and how a CSV is read."""
    p.add_argument(
        "--seat-topic",
        default=None,
        metavar="TOPIC",
        help="seat IMU topic (bag mode; default /seat/imu, else the bag's one */seat/imu; a bag of "
        "several runs needs e.g. --seat-topic /m1/seat/imu)",
    )
    p.add_argument(
        "--floor-topic",
        default=None,
        metavar="TOPIC",
        help="cab-floor IMU topic (bag mode; default the seat topic's <ns>/cab_floor/imu, "
        "/cab_floor/imu for /seat/imu)",
    )
    p.add_argument(
        "--seat",
        choices=("passive", "nss"),
        default="passive",
        help="seat mechanics of the recorded seat (bag mode; default passive)",
    )
    c = p.add_argument_group("CSV files (--csv)", "a header row, then one row per sample")
    c.add_argument("--time-column", metavar="NAME", help="time column (default: the first)")
    c.add_argument(
        "--seat-column", metavar="NAME", help="seat acceleration column (default: the one name with 'seat')"
    )
    c.add_argument(
        "--floor-column", metavar="NAME", help="floor acceleration column (default: the name with 'floor')"
    )
    c.add_argument("--time-unit", choices=("s", "ms", "us", "ns"), default=None,
                   help="unit of the time column when its header names none (default s, checked)")
    p.add_argument(
        "--gravity",
        choices=("included", "removed"),
        default=None,
        help="z includes gravity or not (default: detected from the seat mean, and said; a choice the mean "
        "contradicts is refused)",
    )
    p.add_argument("--units", choices=("m/s2", "g", "mm/s2"), default=None,
                   help="acceleration unit of CSV columns whose header names none, or of a bag whose driver "
                   "does not publish m/s² (default m/s², refused when the mean says g)")


def _add_search(p: argparse.ArgumentParser) -> None:
    """The optimiser: --seed, --maxiter, --popsize."""
    p.add_argument("--seed", type=int, default=0, metavar="N", help="optimiser seed (default 0)")
    p.add_argument(
        "--maxiter",
        type=int,
        default=8,
        metavar="N",
        help="differential-evolution generations (default 8; 0 = local polish only)",
    )
    p.add_argument(
        "--popsize", type=int, default=5, metavar="N", help="population per fitted parameter (default 5)"
    )


def _add_outputs(p: argparse.ArgumentParser) -> None:
    """Outputs: --out, --report, --no-report, --json, --no-progress."""
    p.add_argument("--out", metavar="FILE.yaml", help="write the fitted set as a config YAML for --config")
    p.add_argument(
        "--report",
        default="calibration",
        metavar="DIR",
        help="directory of REPORT.md, calibration.json and PNGs (default calibration/)",
    )
    p.add_argument("--no-report", action="store_true", help="write no report directory")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--strict", action="store_true",
                   help=f"exit {STRICT_EXIT} when the record or the runs carry any finding "
                        "(docs/validity.md)")


def main(args: argparse.Namespace) -> int:
    """Entry point of ``compactor calibrate``."""
    from compactor_ros.jsonutil import json_safe
    from compactor_ros.study.calibration.calreport import write_report
    from compactor_ros.study.runner import default_workers

    cfg = load_cli_config(args)
    keys = [k.strip() for k in str(args.params).split(",") if k.strip()]
    _check_options(args)
    workers = args.workers if args.workers is not None else default_workers()
    common = dict(
        workers=workers,
        dask=args.dask,
        progress=not args.no_progress,
        seed=args.seed,
        maxiter=max(args.maxiter, 1),
        popsize=args.popsize,
        global_search=args.maxiter > 0,
    )
    res = _run_targets(args, cfg, keys, common) if args.targets else _run_record(args, cfg, keys, common)
    withheld = [w["code"] for w in res.get("warnings") or [] if "fit" in (w.get("invalidates") or ())]
    if args.out and withheld:  # a fit whose values mean nothing is not made loadable as a configuration
        print(f"compactor calibrate: --out {args.out}: not written: the fit is not valid "
              f"({', '.join(withheld)})", file=sys.stderr)
    elif args.out:
        _write_out(args.out, cfg, res)
        res["out"] = args.out
    if not args.no_report:
        res["report"] = write_report(args.report, res)
    for w in res.get("warnings") or []:
        print(f"compactor calibrate: {w['severity']}: {w['code']}: {w['message']}", file=sys.stderr)
    if args.json:
        print(json.dumps(json_safe(res), indent=1, allow_nan=False))
    else:
        print(_human(res))
    sys.stdout.flush()
    if args.out and withheld:
        return 2  # refused: the --out asked for was not written (the report and the output say why)
    return exit_code(res.get("warnings") or [], args.strict)


def _check_options(args: argparse.Namespace) -> None:
    """One-line errors for unwritable outputs and out-of-range optimiser options, before any run."""
    if args.out:
        check_output_path(args.out, "--out", directory=False)
    if not args.no_report:
        check_output_path(args.report, "--report", directory=True)
    for name in ("maxiter", "popsize"):
        v = getattr(args, name)
        if v < (0 if name == "maxiter" else 1):
            raise ConfigError(f"--{name}: must be {'>= 0' if name == 'maxiter' else '>= 1'}, got {v}")
    if not 0 <= args.seed < 2**32:  # numpy's seed range; outside it a ValueError traceback after the set-up
        raise ConfigError(f"--seed: must be an integer in [0, 2**32), got {args.seed}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be a positive integer, got {args.workers}")


def _run_targets(args: argparse.Namespace, cfg: Any, keys: list[str], common: dict[str, Any]
                 ) -> dict[str, Any]:
    """Targets mode: load the file, check the keys and --seeds, fit."""
    from compactor_ros.study.calibration import calibrate as cal
    from compactor_ros.study.calibration.targets import load_targets

    targets = load_targets(args.targets, cfg)
    cal.param_specs(cfg, keys)  # bad keys fail before any run
    if args.seeds is not None and args.seeds < 1:
        raise ConfigError(f"--seeds: must be a positive integer, got {args.seeds}")
    return cal.calibrate_targets(cfg, targets, keys, seeds=args.seeds, **common)


def _run_record(args: argparse.Namespace, cfg: Any, keys: list[str], common: dict[str, Any]
                ) -> dict[str, Any]:
    """System identification from a bag or a CSV: the options that apply to the one given, then the fit;
    the CSV reader's notes on stderr."""
    from compactor_ros.bag.csvfile import is_csv
    from compactor_ros.study.calibration import calibrate as cal

    src = args.csv or args.bag
    if args.csv and not is_csv(args.csv):
        what = "no such file" if not os.path.exists(args.csv) else "not a CSV file (a bag? use --bag)"
        raise ConfigError(f"--csv {args.csv}: {what}")
    csv_opts = {"time_column": args.time_column, "seat_column": args.seat_column,
                "floor_column": args.floor_column, "time_unit": args.time_unit}
    given = [k for k, v in csv_opts.items() if v is not None]
    if given and not is_csv(src):
        raise ConfigError(f"--{given[0].replace('_', '-')}: applies to a CSV file, {src} is not one")
    if is_csv(src) and (args.seat_topic or args.floor_topic):
        raise ConfigError(f"--seat-topic/--floor-topic: apply to bags; {src} is a CSV "
                          "(--seat-column/--floor-column)")
    res = cal.calibrate_bag(cfg, src, keys, seat=args.seat, seat_topic=args.seat_topic,
                            floor_topic=args.floor_topic, gravity=args.gravity, units=args.units, **csv_opts,
                            **common)
    if res.get("csv"):
        for note in res["csv"]["notes"]:
            print(f"compactor calibrate: {src}: {note}", file=sys.stderr)
    return res


def _write_out(path: str, cfg: Any, res: dict[str, Any]) -> None:
    """The fitted set as a config YAML for --config."""
    from compactor_ros.study.calibration.calreport import calibrated_yaml

    text = calibrated_yaml(cfg, res)
    try:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as fh:
            fh.write(text)
    except OSError as exc:
        raise ConfigError(f"--out {path}: cannot write ({exc.strerror})") from None


def _human(res: dict[str, Any]) -> str:
    lines = [
        f"compactor calibrate ({res['mode']}): {res['evaluations']} evaluations, {res['runs']} runs, "
        f"{res['wall_s']:.1f} s; cost {res['residual']['cost_initial']:.4g} -> {res['residual']['cost']:.4g}"
    ]
    ident = res["identifiability"]
    c = res.get("csv")
    if c:
        how = "detected from the mean" if c["gravity_detected"] else "as given"
        lines.append(
            f"  data: CSV {res['bag']}, {c['rows']} rows: time '{c['time_column']}' [s], seat "
            f"'{c['seat_column']}', floor '{c['floor_column']}' [m/s²]; gravity {c['gravity_in_file']} "
            f"in the file ({how})"
        )
    for k, v in res["params"].items():
        lo, hi = res["bounds"][k]
        lines.append(
            f"  {k} = {v:.6g} {res['units'][k]} (from {res['initial'][k]:.6g}; range [{lo:g}, {hi:g}]; "
            f"sd {ident['sd'][k]:.3g}{'' if ident['identifiable'][k] else ', NOT identifiable'})"
        )
    for t in res["targets"]:
        lines.append(
            f"  {t['role']:>16}: {t['label']}: target {t['target']:.4g}, initial {t['initial']:.4g}, "
            f"fitted {t['fitted']:.4g}"
        )
    found = res.get("warnings") or []
    if found:
        bad = [w["code"] for w in found if w["severity"] == "invalid" and w["code"] != "FIT_POOR"]
        head = "  findings (docs/validity.md)"
        if any(w["code"] == "FIT_POOR" and w["severity"] == "invalid" for w in found):
            head += ": the fit is NOT valid (FIT_POOR): the fitted values mean nothing"
        elif bad:
            head += f": the record is NOT valid ({', '.join(bad)}): the fit describes a faulty record"
        lines.append(head)
        lines += findings_lines(found, indent="    ")
    if res.get("out"):
        lines.append(f"  wrote {res['out']}")
    if res.get("report"):
        lines.append(f"  report {res['report']['report']}")
    return "\n".join(lines)

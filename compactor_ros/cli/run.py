"""``compactor run``: the distributed graph (plant, controller, metrics, recorder) as separate OS processes.

The resolved configuration is written once to a YAML file that every node loads through ``config_path``
(one source of every number); ROS-level knobs come from ``config/graph.yaml``. Children inherit
``os.environ`` unchanged (the ros-wheels bootstrap re-exec, spec/ros2.md §2) plus
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a temporary ROS_LOG_DIR unless the user set them; the user's
ROS_DOMAIN_ID is used as is. The plant's progress lines (sim time, real-time factor) go to stderr. When the
plant is done the others are stopped by PID with SIGINT, every exit code is checked, and the comfort
report of the metrics node is printed next to ``compactor analyze`` of the bag. Ctrl-C stops everything,
leaves a finalised bag and exits 130.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from compactor_ros.config import Config, load_config
from compactor_ros.errors import BagError, CompactorError, ConfigError

__all__ = ["COMPARED", "GraphRun", "add_parser", "graph_params_file", "main", "run_graph"]

#: Metrics compared between the metrics node's summary and ``compactor analyze`` of the bag.
COMPARED = ("a_w", "vdv", "mtvv", "crest_factor", "a_rms", "seat_value", "psd_peak_below_4hz")

_NODES = ("recorder", "metrics", "controller", "plant")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``compactor run``."""
    p = subparsers.add_parser(
        "run", help="run the ROS 2 node graph (plant, controller, metrics, recorder) and record a bag",
        description="Start the plant, controller, metrics and recorder nodes as separate processes on "
                    "simulated time, record an MCAP bag and print the ride-comfort report.",
    )
    p.add_argument("--model", choices=["1d", "2d", "3d"], help="vehicle model (run.model)")
    p.add_argument("--seat", choices=["passive", "nss", "sac", "sac+nss"], help="seat suspension (run.seat)")
    p.add_argument("--duration", type=float, metavar="S", help="recorded duration [s] (run.duration_s)")
    p.add_argument("--warmup", type=float, metavar="S",
                   help="simulated, unrecorded warm-up [s] (run.warmup_s)")
    p.add_argument("--seed", type=int, metavar="N", help="terrain seed (run.seed)")
    p.add_argument("--config", metavar="FILE", help="YAML file with parameter values")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any parameter (repeatable), e.g. --set seat.k_s=15000")
    p.add_argument("--bag", metavar="DIR",
                   help="bag directory to create (default bags/<model>_<seat>_<time>)")
    p.add_argument("--params-file", metavar="FILE",
                   help="ROS params YAML for the nodes (default: the packaged config/graph.yaml)")
    p.add_argument("--executor", choices=["events", "single"], help="rclpy executor of every node")
    p.add_argument("--timeout", type=float, metavar="S",
                   help="wall-time limit for the plant [s] (default 60 s + 2 x the simulated time)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.add_argument("--keep-logs", action="store_true", help="keep the node logs and run files")
    p.set_defaults(func=main)
    return p


def graph_params_file() -> Path | None:
    """``config/graph.yaml`` of a source checkout, else of the installed share directory."""
    here = Path(__file__).resolve().parents[2] / "config" / "graph.yaml"
    if here.is_file():
        return here
    inst = Path(sys.prefix) / "share" / "compactor_ros" / "config" / "graph.yaml"
    return inst if inst.is_file() else None


def _executable(name: str) -> list[str]:
    """The node's console script next to this interpreter, else ``python -m``."""
    exe = Path(sys.executable).parent / name
    if exe.is_file() and os.access(exe, os.X_OK):
        return [str(exe)]
    return [sys.executable, "-m", f"compactor_ros.nodes.{name}_node"]


def _default_bag(cfg: Config) -> Path:
    return Path("bags") / f"{cfg.run.model}_{cfg.run.seat}_{time.strftime('%Y%m%d-%H%M%S')}"


@dataclass
class GraphRun:
    """Outcome of one graph run."""

    bag: Path
    exit_codes: dict[str, int]
    summary: dict[str, Any] | None
    analysis: dict[str, Any] | None
    wall_s: float
    interrupted: bool = False
    logs: dict[str, Path] = field(default_factory=dict)
    plant: dict[str, Any] | None = None  # the plant's summary: steps, wall_s, real_time_factor, misses

    @property
    def ok(self) -> bool:
        return not self.interrupted and all(c == 0 for c in self.exit_codes.values())


def _child_env(run_dir: Path) -> dict[str, str]:
    env = dict(os.environ)  # unchanged: LD_LIBRARY_PATH and the bootstrap flag travel together
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_LOG_DIR", str(run_dir / "ros_log"))
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _str_list(items: list[str]) -> str:
    """A ``-p name:=VALUE`` string array; an empty one must be [''] (an empty list has no type)."""
    return "[" + ",".join(items) + "]" if items else "['']"


def _child_setup(nice: int) -> None:
    """In each node process before exec: lower priority if asked, and die with ``compactor run``.

    Nodes run in their own sessions (``start_new_session``), so a terminal's Ctrl-C reaches only
    ``compactor run``, which then stops them in order (plant first, recorder last: nothing in flight is
    lost). PR_SET_PDEATHSIG makes the kernel send SIGTERM to a node whose runner died (even by SIGKILL),
    so no node outlives it.
    """
    if nice:
        os.nice(nice)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG = 1 (Linux)
    except (OSError, AttributeError):
        pass


def _stop(procs: dict[str, subprocess.Popen[bytes]], names: list[str], grace: float = 15.0) -> None:
    """SIGINT by PID, bounded wait, then SIGTERM, then SIGKILL."""
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        alive = [n for n in names if procs[n].poll() is None]
        if not alive:
            return
        for n in alive:
            try:
                procs[n].send_signal(sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait
        for n in alive:
            try:
                procs[n].wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


def run_graph(cfg: Config, bag: str | os.PathLike[str], *, params_file: str | Path | None = None,
              executor: str | None = None, timeout: float | None = None, quiet: bool = False,
              keep_logs: bool = False, extra_args: dict[str, list[str]] | None = None,
              analyze: bool = True, without: tuple[str, ...] = (), consumer_nice: int = 5) -> GraphRun:
    """Run the four-node graph for ``cfg`` and record ``bag``.

    Parameters
    ----------
    cfg
        Resolved configuration (model, seat, durations, seed, every model number).
    bag
        Bag directory to create; an existing path is refused.
    params_file
        ROS params YAML (default ``config/graph.yaml``).
    executor
        ``events`` or ``single`` for every node (default: the params file's).
    timeout
        Wall-time limit for the plant [s]; default 60 s + 2 × simulated time.
    quiet
        Do not pass the plant's progress lines through to stderr.
    keep_logs
        Keep the run directory (resolved config, node logs, summary) and report it.
    extra_args
        Additional ``--ros-args`` items per node name (tests, benchmarks).
    analyze
        Also run ``compactor analyze`` on the bag.
    without
        Nodes not to start (benchmarks: e.g. ``("metrics",)``); the plant neither waits for nor paces on them.
    consumer_nice
        Scheduling niceness added to metrics and recorder: on few cores the lock-step pair (plant,
        controller) gets the CPU first and the paced consumers catch up in the gaps (0 = off).
    """
    bag = Path(bag)
    if bag.exists():
        raise BagError(f"bag already exists, refusing to overwrite: {bag}")
    bag.parent.mkdir(parents=True, exist_ok=True)
    run_dir = Path(tempfile.mkdtemp(prefix="compactor-run-"))
    cfg_file = run_dir / "config.yaml"
    cfg_file.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=True))
    summary_file = run_dir / "summary.json"
    params = Path(params_file) if params_file else graph_params_file()
    if params is not None and not params.is_file():
        raise ConfigError(f"--params-file: no such file: {params}")
    controlled = str(cfg.run.seat) in ("sac", "sac+nss")
    names = [n for n in _NODES if (controlled or n != "controller") and n not in without]
    common = ["--ros-args"]
    if params is not None:
        common += ["--params-file", str(params)]
    common += ["-p", f"config_path:={cfg_file}"]
    if executor:
        common += ["-p", f"executor:={executor}"]
    waits = [n for n in names if n != "plant"]
    per_node = {
        "recorder": ["-p", f"bag_path:={bag.resolve()}"],
        "metrics": ["-p", f"summary_path:={summary_file}"],
        "controller": ["-p", f"command_subscribers:={2 if 'recorder' in names else 1}"],
        "plant": ["-p", f"wait_for:={_str_list(waits)}", "-p", f"summary_path:={run_dir / 'plant.json'}",
                  "-p", f"pace:={_str_list([n for n in ('metrics', 'recorder') if n in names])}"],
    }
    for n, items in (extra_args or {}).items():
        per_node.setdefault(n, []).extend(items)
    env = _child_env(run_dir)
    tm_sim = float(cfg.run.warmup_s) + float(cfg.run.duration_s)
    limit = float(timeout) if timeout else 60.0 + 2.0 * tm_sim
    procs: dict[str, subprocess.Popen[bytes]] = {}
    logs: dict[str, Path] = {}
    files = []
    t0 = time.monotonic()
    interrupted = False
    try:
        for n in names:
            logs[n] = run_dir / f"{n}.log"
            fh = open(logs[n], "wb")
            files.append(fh)
            # the plant's progress lines (sim time, RTF) go straight to the user's stderr
            err = None if (n == "plant" and not quiet) else fh
            nice = consumer_nice if n in ("metrics", "recorder") else 0
            procs[n] = subprocess.Popen(_executable(n) + common + per_node[n], env=env,
                                        stdout=fh, stderr=err, stdin=subprocess.DEVNULL,
                                        start_new_session=True,
                                        preexec_fn=lambda k=nice: _child_setup(k))
        plant = procs["plant"]
        deadline = t0 + limit
        lost_controller = False
        while plant.poll() is None:
            dead = [n for n in names if n != "plant" and procs[n].poll() is not None]
            if "controller" in dead:
                # fault tolerance (issue 7): the plant applies its fallback after reply_timeout and the
                # run completes; the controller's exit code is reported (run.ok is False)
                if not lost_controller:
                    lost_controller = True
                    print(f"compactor run: controller exited with code {procs['controller'].returncode}; "
                          "the plant goes on with its fallback command", file=sys.stderr)
                dead.remove("controller")
            if dead:
                raise CompactorError(f"node {dead[0]} exited early with code {procs[dead[0]].returncode}"
                                     f" (log: {logs[dead[0]]})")
            if time.monotonic() > deadline:
                raise CompactorError(f"the plant did not finish within {limit:.0f} s wall time")
            time.sleep(0.05)
        if plant.returncode == 0:
            end = time.monotonic() + 15.0
            while ("metrics" in procs and not summary_file.exists() and time.monotonic() < end
                   and procs["metrics"].poll() is None):
                time.sleep(0.05)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        # plant first (it is the time master), then the consumers so they see everything
        order = ["plant", *[n for n in names if n not in ("plant", "recorder")], "recorder"]
        for n in order:
            if n in procs:
                _stop(procs, [n])
        for fh in files:
            fh.close()
    wall = time.monotonic() - t0
    codes = {n: p.returncode for n, p in procs.items()}
    plant_summary = None
    if (run_dir / "plant.json").exists():
        plant_summary = json.loads((run_dir / "plant.json").read_text())
    summary = None
    if summary_file.exists():
        summary = json.loads(summary_file.read_text())
    analysis = None
    if analyze and (bag / "metadata.yaml").exists() and not interrupted:
        from compactor_ros.cli.analyze import analyze_bag

        analysis = analyze_bag(bag, cfg=cfg)
    if keep_logs:
        logs["run_dir"] = run_dir
    else:
        bad = [n for n, c in codes.items() if c != 0]
        if bad or interrupted:
            logs["run_dir"] = run_dir
        else:
            shutil.rmtree(run_dir, ignore_errors=True)
    return GraphRun(bag, codes, summary, analysis, wall, interrupted, logs, plant_summary)


def _rel(a: Any, b: Any) -> float | None:
    if not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
        return None
    if a == b:
        return 0.0
    d = max(abs(a), abs(b))
    return 100.0 * abs(a - b) / d if d > 0 and math.isfinite(d) else None


def comparison(run: GraphRun) -> dict[str, dict[str, Any]]:
    """Per metric: metrics-node value, analyze value and their difference [%]."""
    out: dict[str, dict[str, Any]] = {}
    s, a = run.summary or {}, run.analysis or {}
    for k in COMPARED:
        out[k] = {"metrics_node": s.get(k), "analyze": a.get(k), "diff_pct": _rel(s.get(k), a.get(k))}
    return out


def _report(run: GraphRun, cfg: Config) -> str:
    lines = [f"compactor run: model {cfg.run.model}, seat {cfg.run.seat}, {cfg.run.duration_s:g} s recorded "
             f"(+{cfg.run.warmup_s:g} s warm-up), seed {cfg.run.seed}; graph wall {run.wall_s:.1f} s",
             "  exit codes   " + ", ".join(f"{n} {c}" for n, c in run.exit_codes.items())]
    if run.plant:
        pl = run.plant
        lines.append(f"  plant        {pl['steps']} steps, {pl['real_time_factor']:.2f}x real time, "
                     f"{pl['misses']} missed replies")
    s = run.summary or {}
    if s:
        lines.append(f"  metrics node {s.get('samples')} samples, comfort {s.get('comfort')}, "
                     f"health zone {s.get('health_zone')}")
    lines.append(f"  {'metric':<20} {'metrics node':>14} {'analyze (bag)':>14} {'diff %':>8}")
    for k, row in comparison(run).items():
        def f(v: Any) -> str:
            return "n/a" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))
        lines.append(f"  {k:<20} {f(row['metrics_node']):>14} {f(row['analyze']):>14} "
                     f"{'n/a' if row['diff_pct'] is None else format(row['diff_pct'], '.3f'):>8}")
    lines.append(f"  bag          {run.bag}")
    if "run_dir" in run.logs:
        lines.append(f"  node logs    {run.logs['run_dir']}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """Entry of ``compactor run``; 0 ok, 1 a node failed, 130 interrupted (2 for user errors, via main)."""
    from compactor_ros.cli.sim import build_overrides

    cfg = load_config(args.config, build_overrides(args))
    bag = Path(args.bag) if args.bag else _default_bag(cfg)
    if args.timeout is not None and not args.timeout > 0:
        raise ConfigError(f"--timeout must be > 0 s, got {args.timeout}")
    run = run_graph(cfg, bag, params_file=args.params_file, executor=args.executor, timeout=args.timeout,
                    keep_logs=args.keep_logs)
    if run.interrupted:
        print(f"compactor run: interrupted; bag {run.bag} finalised" if run.bag.exists()
              else "compactor run: interrupted", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps({"bag": str(run.bag), "exit_codes": run.exit_codes, "wall_s": run.wall_s,
                          "plant": run.plant,
                          "metrics_node": run.summary, "analyze": run.analysis,
                          "comparison": comparison(run)}, sort_keys=True, default=str))
    else:
        print(_report(run, cfg))
    if not run.ok:
        bad = ", ".join(f"{n} ({c})" for n, c in run.exit_codes.items() if c != 0)
        print(f"compactor run: node(s) failed: {bad}; logs in {run.logs.get('run_dir')}", file=sys.stderr)
        return 1
    return 0

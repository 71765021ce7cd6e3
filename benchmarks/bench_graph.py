"""Real-time factor of the node graph at 1 kHz lock-step (SAC+NSS, 3-D) next to a bare rclpy ping-pong.

One run measures, alternately and on the same machine state:
  pingpong   two processes, one reliable raw-CDR message each way per step (ping: JointState bytes as the
             plant's /seat/suspension, pong: the controller's command bytes), the same executor as the
             graph: the fastest lock-step two rclpy processes can do here (the reference)
  graph      full ``compactor run`` graphs (variants below), separate processes
RTF = sim time / wall time of the stepping loop (start-up excluded). CPU us/step per process is read from
/proc/<pid>/stat (utime + stime) at the start and the end of the loop (the plant's 'running' and
'finished' log lines, resp. the ping's), divided by the number of steps.

Graph variants:
  default            config/graph.yaml as shipped (EventsExecutor, raw-CDR step topics), metrics and
                     recorder started with nice +5
  no_nice            as default, all four nodes at the same priority
  sim_time           as default, but the controller on sim time (/clock every step) with the config file
                     (the graph before it took the scenario from /run/config and time from the stamps)
  topics             recorder and metrics on the per-step topics instead of the plant's batch (the graph
                     before the batched feed)
  messages           as default, rclpy message objects instead of raw CDR (fast_cdr false)
  single_executor    SingleThreadedExecutor everywhere
  clock_every_10     /clock every 10th exchange instead of every one
  plant_controller   only plant + controller (no metrics, no recorder): the lock-step loop alone
  lead_100           the plant leads paced consumers by at most 100 steps (acks every 20)

    .venv/bin/python benchmarks/bench_graph.py [--sim 10] [--repeat 1] [--variants default,plant_controller]

Measured 2026-12-17 on the shared 2-core machine (load 4-6 from other jobs), --sim 5 --repeat 3
--variants topics,sim_time,default,plant_controller; means (range), CPU us/step from /proc:
  pingpong          2.84x (2.18-3.62)  ping 190, pong 174 (sum 364)
  topics            0.71x (0.49-0.87)  plant 391, controller 346, metrics 228, recorder 309 (1274)
  sim_time          1.20x (1.06-1.35)  plant 313, controller 359, metrics 65, recorder 101 (837)
  default           1.33x (1.20-1.52)  plant 261, controller 220, metrics 58, recorder 95 (634)
  plant_controller  1.66x (1.48-1.79)  plant 253, controller 218 (471)
At load ~3 (--repeat 2 --variants topics,default): pingpong 3.23-3.45x, default 2.04-2.23x (CPU 470-512:
plant 192-208, controller 172-188, metrics 42-44, recorder 64-72), topics 0.76-1.29x (~1075).
After skipping step topics without readers, flushing the batch only when blocking and a cheaper
SensorMonitor.feed (--sim 20 --repeat 1 --variants default,plant_controller, previous and current code
alternately, 3 runs each, load 2.4-5.7; means): default CPU plant 209 -> 198, controller 190 -> 174, metrics
43 -> 38, recorder 73 -> 68 (515 -> 478; ping-pong 304 -> 284 in the same runs), RTF 2.32x -> 2.61x (0.67 ->
0.68 x the ping-pong); plant + controller 381 -> 347 us/step.
What bounds the rest: docs/graph.md, "Throughput".

Profiling a node: COMPACTOR_PROFILE=DIR makes ``compactor run`` start every node under cProfile and write
DIR/<node>.prof (see compactor_ros/cli/run.py); read with ``python -m pstats``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

NODES = ("plant", "controller", "metrics", "recorder")
VARIANTS: dict[str, tuple[dict[str, list[str]], tuple[str, ...]]] = {
    "default": ({}, ()),
    "no_nice": ({}, ()),  # consumer_nice=0 (see main)
    "sim_time": ({}, ()),  # PATCHES; config_path added in graph()
    "topics": ({"controller": ["-p", "command_subscribers:=2"]}, ()),
    "messages": ({n: ["-p", "fast_cdr:=false"] for n in ("plant", "controller", "metrics")}, ()),
    "single_executor": ({n: ["-p", "executor:=single"] for n in NODES}, ()),
    "clock_every_10": ({"plant": ["-p", "clock_every:=10"]}, ()),
    "plant_controller": ({}, ("metrics", "recorder")),
    "lead_100": ({"plant": ["-p", "max_lead_steps:=100"], "metrics": ["-p", "ack_every:=20"],
                  "recorder": ["-p", "ack_every:=20"]}, ()),
}
#: Node-specific values patched into a copy of config/graph.yaml (``-p`` cannot override those: rcl gives a
#: params file's node-name entries precedence over the ``/**`` ones that ``-p`` writes).
PATCHES: dict[str, dict[str, dict[str, Any]]] = {
    "topics": {"plant": {"step_batch": 0}, "metrics": {"step_source": "topics", "use_sim_time": True},
               "recorder": {"step_source": "topics"}, "controller": {"use_sim_time": True}},
    "sim_time": {"controller": {"use_sim_time": True}},
}
_TCK = os.sysconf("SC_CLK_TCK")


def proc_cpu_s(pid: int) -> float | None:
    """utime + stime [s] of a process (also of a not yet reaped zombie), None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / _TCK  # fields 14, 15 of proc(5)


class LoopWindow(threading.Thread):
    """Watch ``log`` for the loop's start and end lines; snapshot every pid's CPU at both."""

    def __init__(self, pids: dict[str, int], log: Path, start: str, end: str, limit_s: float) -> None:
        super().__init__(daemon=True)
        self.pids, self.log, self.start_re, self.end_re = pids, log, re.compile(start), re.compile(end)
        self.limit_s = limit_s
        self.cpu0: dict[str, float | None] = {}
        self.cpu1: dict[str, float | None] = {}
        self.wall = 0.0

    def _snap(self) -> dict[str, float | None]:
        return {n: proc_cpu_s(p) for n, p in self.pids.items()}

    def run(self) -> None:
        deadline = time.monotonic() + self.limit_s
        started = False
        t0 = 0.0
        while time.monotonic() < deadline:
            text = self.log.read_text(errors="replace") if self.log.exists() else ""
            if not started and self.start_re.search(text):
                self.cpu0, t0, started = self._snap(), time.monotonic(), True
            if started:
                # the last reading of each process (a consumer may exit before the end line is seen)
                self.cpu1.update({n: c for n, c in self._snap().items() if c is not None})
                if self.end_re.search(text):
                    self.wall = time.monotonic() - t0
                    return
            time.sleep(0.01)

    def us_per_step(self, steps: int) -> dict[str, float | None]:
        out: dict[str, float | None] = {}
        for n in self.pids:
            a, b = self.cpu0.get(n), self.cpu1.get(n)
            out[n] = 1e6 * (b - a) / steps if a is not None and b is not None and steps else None
        return out


# --- the reference: a bare two-process rclpy lock-step ping-pong -------------------------------------------
def _pp_child(role: str, steps: int, executor: str) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from compactor_ros.bag.simbag import cdr_joint_state
    from compactor_ros.nodes import make_executor
    from compactor_ros.nodes._convert import stamp_from_cdr

    rclpy.init()
    node = Node(f"bench_{role}")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    ex = make_executor(executor)
    ex.add_node(node)
    dt = 1_000_000
    warm = 50
    final = (warm + steps - 1) * dt
    got = [-1]
    if role == "pong":
        pub = node.create_publisher(JointState, "/bench/pong", qos)

        def answer(data: bytes) -> None:
            t = stamp_from_cdr(data)
            pub.publish(cdr_joint_state(t, ["seat_actuator"], (), (), (0.0,)))
            got[0] = t

        node.create_subscription(JointState, "/bench/ping", answer, qos, raw=True)
        end = time.monotonic() + 60.0 + steps / 100.0
        while got[0] < final and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        time.sleep(0.2)  # let the last reply go out
    else:
        pub = node.create_publisher(JointState, "/bench/ping", qos)

        def reply(data: bytes) -> None:
            got[0] = stamp_from_cdr(data)

        sub = node.create_subscription(JointState, "/bench/pong", reply, qos, raw=True)
        end = time.monotonic() + 30.0
        while (pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)

        def exchange(t: int, timeout: float) -> bool:
            pub.publish(cdr_joint_state(t, ["seat_suspension", "seat_heave"], (0.0, 0.0), (0.0, 0.0),
                                        (0.0, 0.0)))
            stop = time.monotonic() + timeout
            while got[0] != t:
                if time.monotonic() > stop:
                    return False
                ex.spin_once(timeout_sec=timeout)
            return True

        for k in range(warm):  # discovery in both directions: retry until every reply arrives
            while not exchange(k * dt, 0.2):
                pass
        print("running", flush=True)
        t0 = time.monotonic()
        for k in range(warm, warm + steps):
            if not exchange(k * dt, 5.0):
                print(f"lost reply at step {k}", flush=True)
                return 1
        wall = time.monotonic() - t0
        res = {"steps": steps, "wall_s": wall, "real_time_factor": steps * 1e-3 / wall}
        print("finished: " + json.dumps(res), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def pingpong(steps: int, executor: str, tmp: Path) -> dict[str, Any]:
    """Run the two ping-pong processes; RTF and CPU us/step of each."""
    logs = {r: tmp / f"pp_{r}_{time.monotonic_ns()}.log" for r in ("pong", "ping")}
    procs = {}
    for r in ("pong", "ping"):
        with open(logs[r], "wb") as fh:
            procs[r] = subprocess.Popen([sys.executable, __file__, "--pp-role", r, "--pp-steps", str(steps),
                                         "--pp-executor", executor], stdout=fh, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL)
    win = LoopWindow({r: p.pid for r, p in procs.items()}, logs["ping"], r"^running$", r"finished: ",
                     120.0 + steps / 50.0)
    win.start()
    for p in procs.values():
        try:
            p.wait(timeout=180.0 + steps / 50.0)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    win.join(timeout=5.0)
    m = re.search(r"finished: (\{.*\})", logs["ping"].read_text())
    res = json.loads(m.group(1)) if m else {}
    return {"rtf": res.get("real_time_factor"), "steps": steps, "loop_wall_s": res.get("wall_s"),
            "exit_codes": {r: p.returncode for r, p in procs.items()},
            "cpu_us_per_step": win.us_per_step(steps), "log": str(logs["ping"]) if not m else None}


def graph(cfg: Any, name: str, bag: Path, sim_s: float) -> dict[str, Any]:
    """One ``compactor run`` graph of the variant ``name``."""
    import yaml

    from compactor_ros.cli.run import graph_params_file, run_graph

    extra, without = VARIANTS[name]
    params = None
    if name in PATCHES:
        doc = yaml.safe_load(graph_params_file().read_text())
        for node, values in PATCHES[name].items():
            doc.setdefault(node, {}).setdefault("ros__parameters", {}).update(values)
        params = bag.parent / f"graph_{name}.yaml"
        params.write_text(yaml.safe_dump(doc))
        if "controller" in PATCHES[name]:  # on sim time with the file, as before /run/config
            extra = {**extra, "controller": [*extra.get("controller", []), "-p",
                                             f"config_path:={bag.parent / 'controller_config.yaml'}"]}
            (bag.parent / "controller_config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=True))
    box: dict[str, LoopWindow] = {}

    def watch(pids: dict[str, int], run_dir: Path) -> None:
        box["w"] = LoopWindow(pids, run_dir / "plant.log", r"running \S+ / \S+:", r"finished: \{",
                              120.0 + 30.0 * sim_s)
        box["w"].start()

    t0 = time.monotonic()
    run = run_graph(cfg, bag, params_file=params, quiet=True, extra_args=extra, without=without,
                    analyze=False, timeout=60.0 + 20.0 * sim_s, keep_logs=True,
                    consumer_nice=0 if name == "no_nice" else 5, on_start=watch)
    pl = run.plant or {}
    steps = int(pl.get("steps") or 0)
    if "w" in box:
        box["w"].join(timeout=5.0)
    cpu = box["w"].us_per_step(steps) if "w" in box else {}
    own = {"plant": pl.get("cpu_us_per_step")}  # each node's own process_time between running and finished
    for n in ("controller", "metrics", "recorder"):
        log = run.logs.get(n)
        if log is not None and Path(log).is_file():
            m = re.search(r"cpu: [0-9.]+ s over \d+ steps \(([0-9.]+) us/step\)", Path(log).read_text())
            own[n] = float(m.group(1)) if m else None
    return {"variant": name, "rtf": pl.get("real_time_factor"), "steps": steps,
            "loop_wall_s": pl.get("wall_s"),
            "graph_wall_s": time.monotonic() - t0, "misses": pl.get("misses"), "exit_codes": run.exit_codes,
            "cpu_us_per_step": cpu, "node_cpu_us_per_step": own, "run_dir": str(run.logs.get("run_dir"))}


def _fmt_cpu(cpu: dict[str, float | None]) -> str:
    vals = [v for v in cpu.values() if v is not None]
    return ", ".join(f"{k} {v:.0f}" for k, v in cpu.items() if v is not None) + f"; sum {sum(vals):.0f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim", type=float, default=10.0, help="simulated seconds per graph run (warm-up 0)")
    ap.add_argument("--model", default="3d")
    ap.add_argument("--seat", default="sac+nss")
    ap.add_argument("--variants", default="default", help=f"comma-separated, of {', '.join(VARIANTS)}")
    ap.add_argument("--repeat", type=int, default=1, help="alternate ping-pong and graph this many times")
    ap.add_argument("--no-pingpong", action="store_true")
    ap.add_argument("--executor", default="events", help="executor of the ping-pong (the graph's default)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--pp-role", choices=["ping", "pong"], help=argparse.SUPPRESS)
    ap.add_argument("--pp-steps", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--pp-executor", default="events", help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="bench-graph-roslog-"))
    if args.pp_role:
        return _pp_child(args.pp_role, args.pp_steps, args.pp_executor)
    unknown = [v for v in args.variants.split(",") if v not in VARIANTS]
    if unknown:
        ap.error(f"unknown variant(s) {', '.join(unknown)}; known: {', '.join(VARIANTS)}")

    from compactor_ros.config import load_config

    cfg = load_config(None, [f"run.model={args.model}", f"run.seat={args.seat}",
                             f"run.duration_s={args.sim}", "run.warmup_s=0.0"])
    steps = round(args.sim * 1000)
    out: list[dict[str, Any]] = []
    tmp = Path(tempfile.mkdtemp(prefix="bench-graph-"))
    print(f"bench_graph: {args.model} / {args.seat}, {args.sim:g} s sim at 1 kHz, load avg "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    i = 0
    for rep in range(args.repeat):
        todo = ([] if args.no_pingpong else ["pingpong"]) + args.variants.split(",")
        for name in todo:
            load = os.getloadavg()[0]
            if name == "pingpong":
                rec = pingpong(steps, args.executor, tmp)
                rec["variant"] = "pingpong"
            else:
                rec = graph(cfg, name, tmp / f"{i}_{name}", args.sim)
            i += 1
            rec["repeat"], rec["load_avg_1min"] = rep, load
            out.append(rec)
            rtf = rec["rtf"]
            if not rtf:
                print(f"  {name:<18} failed: {rec['exit_codes']} {rec.get('run_dir') or rec.get('log')}",
                      flush=True)
                continue
            print(f"  {name:<18} RTF {rtf:5.2f}x  ({rec['steps']} steps in {rec['loop_wall_s']:.2f} s, "
                  f"{1e6 * rec['loop_wall_s'] / rec['steps']:.0f} us/step; load {load:.2f})\n"
                  f"  {'':<18} CPU us/step (/proc): {_fmt_cpu(rec['cpu_us_per_step'])}"
                  + (f"\n  {'':<18} CPU us/step (nodes' own): {_fmt_cpu(rec['node_cpu_us_per_step'])}"
                     if "node_cpu_us_per_step" in rec else ""), flush=True)
    pp = [r["rtf"] for r in out if r["variant"] == "pingpong" and r["rtf"]]
    for name in args.variants.split(","):
        g = [r["rtf"] for r in out if r["variant"] == name and r["rtf"]]
        if pp and g:
            print(f"  {name}: {sum(g) / len(g):.2f}x real time = {sum(g) / sum(pp) * len(pp) / len(g):.2f} x "
                  f"the ping-pong ({sum(pp) / len(pp):.2f}x)", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Real-time factor of the full node graph at 1 kHz lock-step (SAC+NSS, 3-D), and what limits it.

Variants (each a full ``compactor run`` graph of separate processes; RTF = sim time / wall time of the
plant's loop, startup excluded):
  default            EventsExecutor, raw-CDR step topics, use_sim_time on controller/metrics
                     (config/graph.yaml), metrics and recorder started with nice +5
  no_nice            as default, all four nodes at the same priority
  no_sim_time        as default, use_sim_time false on controller/metrics (no /clock callbacks there)
  messages           as default, rclpy message objects instead of raw CDR (fast_cdr false)
  single_executor    SingleThreadedExecutor everywhere
  clock_every_10     /clock every 10th exchange instead of every one (one DDS sample less per step)
  lean               clock_every_10 + no_sim_time together
  plant_controller   only plant + controller (no metrics, no recorder): the lock-step loop alone

    .venv/bin/python benchmarks/bench_graph.py [--sim 60] [--variants default,messages] [--model 3d]

Measured 2026-12-12 on the shared 2-core machine (RTF; CPU us/step per process):
  60 s sim, load avg 5-7 (other jobs): default 1.06x, no_sim_time 1.30x, messages 0.98x,
      single_executor 0.49x, clock_every_10 1.53x, plant_controller 2.78x
  30 s sim, load avg ~1:               default 1.60x (plant 312, controller 240, metrics 164, recorder 232),
      lean 1.98x (276, 176, 116, 198), plant_controller 3.73x (144, 129)
What limits it: CPU per delivered DDS sample in rclpy (~30-45 us on the reader side, ~15-20 us per reader on
the writer side), ~10 deliveries per step, summed over four processes on two cores (~0.95 ms CPU per step by
default). The numerics are cheap (plant step 27 us, Fuzzy-PID 5 us, ISO accumulator 4 us, MCAP write 4 us).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

NODES = ("plant", "controller", "metrics", "recorder")
VARIANTS = {
    "default": ({}, ()),
    "no_nice": ({}, ()),  # consumer_nice=0 (see main)
    "no_sim_time": ({"controller": ["-p", "use_sim_time:=false"], "metrics": ["-p", "use_sim_time:=false"],
                     "recorder": ["-p", "use_sim_time:=false"]}, ()),
    "messages": ({n: ["-p", "fast_cdr:=false"] for n in ("plant", "controller", "metrics")}, ()),
    "single_executor": ({n: ["-p", "executor:=single"] for n in NODES}, ()),
    "clock_every_10": ({"plant": ["-p", "clock_every:=10"]}, ()),
    "lean": ({"plant": ["-p", "clock_every:=10"], "controller": ["-p", "use_sim_time:=false"],
              "metrics": ["-p", "use_sim_time:=false"]}, ()),
    "plant_controller": ({}, ("metrics", "recorder")),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim", type=float, default=60.0, help="simulated seconds per variant (warm-up 0)")
    ap.add_argument("--model", default="3d")
    ap.add_argument("--seat", default="sac+nss")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="bench-graph-roslog-"))

    from compactor_ros.cli.run import run_graph
    from compactor_ros.config import load_config

    cfg = load_config(None, [f"run.model={args.model}", f"run.seat={args.seat}",
                             f"run.duration_s={args.sim}", "run.warmup_s=0.0"])
    out = []
    tmp = Path(tempfile.mkdtemp(prefix="bench-graph-"))
    print(f"bench_graph: {args.model} / {args.seat}, {args.sim:g} s sim at 1 kHz, load avg "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    for i, name in enumerate(args.variants.split(",")):
        extra, without = VARIANTS[name]
        t0 = time.monotonic()
        run = run_graph(cfg, tmp / f"{i}_{name}", quiet=True, extra_args=extra, without=without,
                        analyze=False, timeout=60.0 + 20.0 * args.sim, keep_logs=True,
                        consumer_nice=0 if name == "no_nice" else 5)
        pl = run.plant or {}
        cpu = {"plant": pl.get("cpu_us_per_step")}
        for n in ("controller", "metrics", "recorder"):
            log = run.logs.get(n)
            if log is not None and Path(log).is_file():
                m = re.search(r"cpu: [0-9.]+ s over \d+ steps \(([0-9.]+) us/step\)", Path(log).read_text())
                cpu[n] = float(m.group(1)) if m else None
        rec = {"variant": name, "rtf": pl.get("real_time_factor"), "steps": pl.get("steps"),
               "loop_wall_s": pl.get("wall_s"), "graph_wall_s": time.monotonic() - t0,
               "misses": pl.get("misses"), "exit_codes": run.exit_codes,
               "load_avg_1min": os.getloadavg()[0], "cpu_us_per_step": cpu}
        out.append(rec)
        rtf = rec["rtf"]
        print(f"  {name:<18} RTF {rtf:6.2f}x  ({rec['steps']} steps in {rec['loop_wall_s']:.1f} s, "
              f"{1e6 * rec['loop_wall_s'] / rec['steps']:.0f} us/step; misses {rec['misses']}; "
              f"load {rec['load_avg_1min']:.2f}; exit {run.exit_codes})\n"
              f"  {'':<18} CPU us/step: " + ", ".join(f"{k} {v:.0f}" for k, v in cpu.items() if v)
              if rtf else
              f"  {name:<18} failed: {run.exit_codes} logs {run.logs.get('run_dir')}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Cost of the Fuzzy-PID gain scheduler and controller update, with scikit-fuzzy's compute() for comparison.

Usage: ``.venv/bin/python benchmarks/bench_fuzzy.py [--n 200000]``. Prints microseconds per call.
Target: <= 3 us per evaluation of all three gains; the 1 kHz loop calls update() once per exchange.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from compactor_ros.config import load_config
from compactor_ros.control import make_controller
from compactor_ros.control.fuzzy import TABLE3, FuzzyGainScheduler


def per_call_us(fn, args_list, repeat: int = 3) -> float:
    """Best of ``repeat`` passes over ``args_list``, microseconds per call."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for a in args_list:
            fn(*a)
        best = min(best, (time.perf_counter() - t0) / len(args_list))
    return best * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000, help="calls per timing pass")
    ap.add_argument("--n-skfuzzy", type=int, default=100, help="skfuzzy compute() calls")
    args = ap.parse_args()

    cfg = load_config(overrides={"run.seat": "sac"})
    rng = np.random.default_rng(0)
    e = rng.uniform(-0.015, 0.015, args.n).tolist()
    ec = rng.uniform(-0.27, 0.27, args.n).tolist()
    v = rng.uniform(-0.3, 0.3, args.n).tolist()

    t0 = time.perf_counter()
    fz = FuzzyGainScheduler(cfg.controller.e_max, cfg.controller.ec_max)
    fz.gains(0.0, 0.0)
    print(f"first gains() incl. numba load/compile: {(time.perf_counter() - t0) * 1e3:.1f} ms")

    pairs = list(zip(e, ec, strict=True))
    print(f"gains() [3 gains, exact centroid, numba]: {per_call_us(fz.gains, pairs):7.3f} us")
    n_py = max(1000, args.n // 20)
    print(f"gains_reference_python() [same, pure Python]: "
          f"{per_call_us(fz.gains_reference_python, pairs[:n_py], 1):7.3f} us")
    pairs64 = [(np.float64(a), np.float64(b)) for a, b in pairs[: args.n // 4]]
    print(f"gains() with numpy float64 inputs:        {per_call_us(fz.gains, pairs64):7.3f} us")

    dt = cfg.run.dt_exchange
    for law, act, lag in (("fuzzy-pid", "ideal", 0.0), ("fuzzy-pid", "semi-active", 0.0),
                          ("fuzzy-pid", "semi-active", 0.01), ("skyhook", "semi-active", 0.0)):
        c = cfg.with_overrides({"controller.law": law, "controller.actuator": act, "controller.lag_s": lag})
        ctrl = make_controller(c)
        rows = [(k * dt, a, b, w) for k, (a, b, w) in enumerate(zip(e, ec, v, strict=True))]

        best = float("inf")
        for _ in range(3):
            ctrl.reset()
            t0 = time.perf_counter()
            for r in rows:
                ctrl.update(*r)
            best = min(best, (time.perf_counter() - t0) / len(rows))
        print(f"update() {law:9s} {act:11s} lag {lag:5.3f} s: {best * 1e6:7.3f} us")

    try:
        from compactor_ros.control.reference import SkfuzzyReference
    except ImportError:
        return
    try:
        ref = SkfuzzyReference(TABLE3, cfg.controller.e_max, cfg.controller.ec_max)
    except ImportError:
        print("scikit-fuzzy not installed: no comparison")
        return
    sk = pairs[: args.n_skfuzzy]
    us = per_call_us(ref.compute, sk, 1)
    ratio = us / per_call_us(fz.gains, pairs)
    print(f"scikit-fuzzy compute() [reference]:       {us:9.1f} us  ({ratio:.0f}x slower)")


if __name__ == "__main__":
    main()

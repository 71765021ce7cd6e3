"""Speed of the ISO 2631-1 evaluation: offline evaluate(), streaming ComfortAccumulator, bag reading.

Run: ``.venv/bin/python benchmarks/bench_comfort.py`` (prints one line per measurement).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import signal

from compactor_ros.comfort import ComfortAccumulator, evaluate
from compactor_ros.config import load_config


def _signal(T: float, fs: float, seed: int = 0) -> np.ndarray:
    x = np.random.default_rng(seed).standard_normal(round(T * fs))
    return signal.sosfilt(signal.butter(2, [0.5, 60.0], btype="band", fs=fs, output="sos"), x)


def _best(fn, repeat: int = 3) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    cfg = load_config()
    fs = 1000.0
    for T in (60.0, 3600.0):
        x = _signal(T, fs)
        fl = _signal(T, fs, 1)
        t = _best(lambda x=x, fl=fl: evaluate(x, fs, floor=fl, cfg=cfg), 1 if T > 100 else 3)
        print(f"evaluate (seat + floor), {T:g} s at 1 kHz: {t * 1e3:.1f} ms")
    x = _signal(60.0, fs)
    fl = _signal(60.0, fs, 1)

    def stream() -> None:
        acc = ComfortAccumulator(fs, cfg=cfg, with_floor=True)
        for a, b in zip(x, fl, strict=True):
            acc.add(a, b)
        acc.result()

    t = _best(stream)
    print(f"ComfortAccumulator.add (seat + floor) + result: {t / x.size * 1e6:.2f} us/sample "
          f"({t:.2f} s for 60 s at 1 kHz)")
    off = evaluate(x, fs, floor=fl, cfg=cfg).to_dict()
    acc = ComfortAccumulator(fs, cfg=cfg, with_floor=True)
    acc.add_block(x, fl)
    on = acc.result().to_dict()
    for k in ("a_w", "vdv", "mtvv", "crest_factor", "seat_value"):
        print(f"streaming vs offline {k}: {100 * (on[k] / off[k] - 1):+.4f} %")
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's test/ fixtures
    try:
        from compactor_ros.bag import read_imu
        from test.unit.test_bag_reader import make_imu_bag
    except ImportError:
        return
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "bag"
        make_imu_bag(p, fs=1000.0, T=60.0)
        t = _best(lambda: read_imu(p, "/seat/imu"), 1)
        print(f"read_imu, 60 000 Imu messages (rosbags-written MCAP): {t:.2f} s")


if __name__ == "__main__":
    main()

"""``compactor run --realtime`` (hardware in the loop, docs/hil.md) started as a user starts it.

1. Our live controller against the real-time plant for 10 s: the stamps are wall-clock stamps, and the
   summary's timing (period jitter, overruns, real-time factor, commanded fraction) is recomputed from the
   stamps in the recorded bag; a controller stalled past the command timeout by a loaded machine ends the
   run with its documented exit 4 and COMMAND_STALE, which the test accepts (how fresh the commands of a
   healthy run are is benchmarks/bench_live.py's).
2. ``--controller external``: the test's own rclpy node publishes a constant force on the run's command
   topic; the seat signal in the bag equals an in-process simulation that applies that force from the step
   the plant says the first command arrived (the plant applied exactly it, every step after).

Latency numbers are for benchmarks/bench_live.py and the issue note, not asserted tightly here.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from test.graph._hil import finish as _finish
from test.graph._hil import params_file as _params_file
from test.graph._hil import run_realtime as _run
from test.nodes._procs import wait_until
from test.nodes.test_realtime_plant import _Listener

pytestmark = pytest.mark.graph


def _lateness_ms(stamps_ns: np.ndarray, dt_ns: int) -> np.ndarray:
    """Start lateness of each step from its stamp: stamp_k - (stamp_0 + k dt), shifted so step 0 is on time
    (the plant's first deadline is on schedule, nodes/plant_node.py)."""
    k = np.arange(stamps_ns.size, dtype=np.int64)
    late = (stamps_ns - stamps_ns[0] - k * dt_ns).astype(np.float64)
    return (late - min(late.min(), 0.0)) / 1e6


def test_realtime_run_with_our_controller_timing_from_the_bag(tmp_path: Path) -> None:
    from compactor_ros.bag.reader import read_imu

    duration = 10.0
    ns = f"/hil_{os.getpid()}"
    t0 = time.time()
    rep = _finish(_run(tmp_path, ns, "--duration", str(duration)), 180.0, stale_ok=True)
    pl = rep["plant"]
    assert pl["realtime"] is True and pl["steps"] == 10_000
    # the timing numbers are consistent with each other and with the bag (below); how close to 1.0 the
    # real-time factor is on a quiet machine is measured by benchmarks/bench_live.py, how fresh the commands
    # of a healthy run are is in docs/hil.md: not asserted here (a loaded machine would move them)
    assert pl["real_time_factor"] == pytest.approx(duration / pl["wall_s"], rel=1e-9)
    assert pl["commanded_fraction"] == pytest.approx(1 - pl["steps_without_command"] / pl["steps"], abs=1e-9)
    assert 0.0 <= pl["command_age_p50_ms"] <= pl["command_age_p99_ms"] <= pl["command_age_max_ms"]
    assert pl["skipped_steps"] == 0
    imu = read_imu(tmp_path / "bag", f"{ns}/seat/imu")
    stamps = imu.stamp0_ns + np.round(np.asarray(imu.t) * 1e9).astype(np.int64)
    assert abs(stamps[0] / 1e9 - t0) < 60  # wall-clock stamps, not simulated time
    assert stamps.size == pl["steps"]  # loopback, best effort: none lost
    late = _lateness_ms(stamps, 1_000_000)
    # the plant times its step starts on the steady clock and stamps them with the system clock right after:
    # the two agree to a few tens of µs per step
    assert np.percentile(late, 50) == pytest.approx(pl["period_jitter_p50_ms"], abs=0.05)
    assert np.percentile(late, 99) == pytest.approx(pl["period_jitter_p99_ms"], abs=0.1)
    assert late.max() == pytest.approx(pl["period_jitter_max_ms"], abs=0.2)
    overruns = int(np.count_nonzero(late > 1.0))
    assert abs(overruns - pl["overruns"]) <= max(3, 0.02 * pl["overruns"])
    span = (stamps[-1] - stamps[0]) / 1e9 + 1e-3
    assert span == pytest.approx(pl["wall_s"], abs=0.002 + pl["period_jitter_max_ms"] / 1e3)
    assert rep["metrics_node"]["complete"] is True
    assert rep["comparison"]["a_w"]["diff_pct"] < 0.1


def _seat_signal_in_process(cfg, n_warmup: int, n: int, j: int, force: float) -> np.ndarray:
    """The real-time plant's stepping (nodes/plant_node.py _run_realtime) in process: u = 0 until step j,
    then ``force`` held."""
    from compactor_ros.model.plant import Plant

    plant = Plant(cfg)
    m = plant.reset()
    for _ in range(n_warmup):
        m = plant.step(0.0)
    out = np.empty(n)
    for k in range(n):
        out[k] = m.seat_acc
        if k < n - 1:
            m = plant.step(force if k >= j else 0.0)
    return out


def test_external_controller_constant_force_applied(tmp_path: Path) -> None:
    from compactor_ros.bag.reader import read_imu
    from compactor_ros.config import load_config

    force, duration = 55.25, 3.0
    ns = f"/hilx_{os.getpid()}"
    listener = _Listener(effort=force, namespace=ns)
    try:
        # a 2 s command timeout: which force is applied from which step is tested here, not the safe state
        # a stall of a loaded machine would trigger at the default 50 ms (test_hil_safety.py)
        proc = _run(tmp_path, ns, "--duration", str(duration), "--controller", "external", "--params-file",
                    str(_params_file(tmp_path, command_timeout_ms=2000.0)))
        assert wait_until(lambda: proc.poll() is not None or (tmp_path / "bag").exists(), 60.0)
        rep = _finish(proc, 120.0)
    finally:
        listener.close()
    assert "controller" not in rep["exit_codes"]
    pl = rep["plant"]
    assert pl["applied_command_min_n"] == pl["applied_command_max_n"] == force
    j, n = pl["steps_without_command"], pl["steps"]
    assert 0 <= j < n and pl["commanded_fraction"] == pytest.approx(1 - j / n, abs=1e-9)
    cfg = load_config(None, ["run.model=1d", "run.seat=sac+nss", f"run.duration_s={duration}",
                             "run.warmup_s=0.5"])
    imu = read_imu(tmp_path / "bag", f"{ns}/seat/imu")
    seat = np.asarray(imu.az) - float(cfg.gravity)
    assert seat.size == n
    ref = _seat_signal_in_process(cfg, pl["n_warmup"], n, j, force)
    np.testing.assert_allclose(seat, ref, rtol=0, atol=1e-9)
    # and not the passive answer: the force made a difference
    assert np.max(np.abs(_seat_signal_in_process(cfg, pl["n_warmup"], n, n, 0.0) - seat)) > 1e-3

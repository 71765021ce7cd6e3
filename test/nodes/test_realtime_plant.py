"""The real-time plant (``realtime:=true``, docs/hil.md) started by hand, as a user starts it.

1. plant + our live controller (``overrides:=[run.seat=sac+nss]``, ``deflection_source:=estimate``): the
   run takes the simulated time on the wall clock, the stamps are wall-clock stamps, the summary's timing
   fields are there and plausible, the commands are applied on nearly every step.
2. a foreign command publisher (this test's own rclpy node, constant effort) replaces the controller: the
   plant applies exactly that force.

Latency and jitter numbers are not asserted tightly here (they belong in the benchmark): only plausibility.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest

from test.nodes._procs import NodeProc, wait_until

pytestmark = pytest.mark.graph

DURATION = 4.0
#: A 2 s command timeout: these tests are about timing and following, not the safe state that a loaded
#: machine's 100 ms stall of the controller rightly triggers at the default 50 ms (exit 4; test_hil_safety).
SCENARIO = ["-p", "model:=1d", "-p", "seat:=sac+nss", "-p", f"duration_s:={DURATION}", "-p", "warmup_s:=0.5",
            "-p", "realtime:=true", "-p", "discovery_s:=1.0", "-p", "start_timeout:=20.0",
            "-p", "command_timeout_ms:=2000.0"]


class _Listener:
    """The test's own rclpy node: seat IMU stamps with their arrival wall time; optionally a command
    publisher of a constant effort (a user's controller)."""

    def __init__(self, effort: float | None = None, namespace: str = "") -> None:
        import rclpy
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu, JointState

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("rt_test_listener", context=self.ctx, namespace=namespace)
        self.rx: list[tuple[int, int]] = []  # (stamp ns, time.time_ns at arrival)
        self.node.create_subscription(Imu, "seat/imu", self._on_imu, qos_profile_sensor_data)
        self.pub = None
        if effort is not None:
            self.pub = self.node.create_publisher(JointState, "seat/command", 10)
            self._msg = JointState(name=["seat_actuator"], effort=[float(effort)])
            self.node.create_timer(0.002, self._tick)
        from rclpy.executors import SingleThreadedExecutor

        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = False
        self.th = threading.Thread(target=self._spin, daemon=True)
        self.th.start()

    def _on_imu(self, msg) -> None:
        self.rx.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, time.time_ns()))

    def _tick(self) -> None:
        self._msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(self._msg)

    def _spin(self) -> None:
        while not self._stop and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop = True
        self.th.join(timeout=5.0)
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def _check_timing(s: dict, rx: list[tuple[int, int]]) -> None:
    assert s["realtime"] is True and s["steps"] == int(DURATION * 1000)
    # the real-time factor is simulated / wall time; how close it is to 1 on a quiet machine is measured by
    # benchmarks/bench_live.py (a loaded machine moves it), here its definition and the bounds that hold
    # whatever the load (the absolute schedule never runs ahead: wall >= simulated)
    assert s["real_time_factor"] == pytest.approx(DURATION / s["wall_s"], rel=1e-9)
    assert s["wall_s"] >= DURATION * (1 - 1e-3)
    for key in ("period_jitter_p50_ms", "period_jitter_p99_ms", "period_jitter_max_ms", "overruns",
                "overrun_episodes", "skipped_steps", "command_age_p50_ms", "command_age_p99_ms",
                "command_age_max_ms", "steps_without_command", "catch_up"):
        assert key in s, key
    assert s["skipped_steps"] == 0
    assert 0.0 <= s["period_jitter_p50_ms"] <= s["period_jitter_p99_ms"] <= s["period_jitter_max_ms"]
    assert s["overruns"] <= s["steps"]
    assert 0.0 <= s["command_age_p50_ms"] <= s["command_age_p99_ms"] <= s["command_age_max_ms"]
    assert s["commanded_fraction"] == pytest.approx(1 - s["steps_without_command"] / s["steps"], abs=1e-9)
    # stamps on the wall clock: near the arrival time, spanning the run's duration
    assert len(rx) >= 0.5 * s["steps"]  # best effort: a few may be lost, most are not
    lag = [(t_rx - t) / 1e9 for t, t_rx in rx]
    assert min(lag) > -0.05 and sorted(lag)[len(lag) // 2] < 0.1
    span = (rx[-1][0] - rx[0][0]) / 1e9
    assert span == pytest.approx(DURATION * len(rx) / s["steps"], rel=0.1) or span <= DURATION * 1.05


def test_realtime_plant_with_live_controller(tmp_path: Path) -> None:
    listener = _Listener()
    ctl = NodeProc("controller", ["--ros-args", "-p", "overrides:=[run.seat=sac+nss,run.model=1d]",
                                  "-p", "deflection_source:=estimate"], tmp_path)
    plant = None
    try:
        assert ctl.wait_for_line("live (wall clock", 30.0), ctl.stderr
        summary = tmp_path / "plant.json"
        plant = NodeProc("plant", ["--ros-args", *SCENARIO, "-p", f"summary_path:={summary}"], tmp_path)
        assert plant.wait(60.0) == 0, plant.stderr
        s = json.loads(summary.read_text())
        _check_timing(s, list(listener.rx))
        assert "finished (real time)" in plant.stderr
        # the live controller sees the plant's 'finished' status and ends on its own
        assert wait_until(lambda: ctl.proc.poll() is not None, 15.0), ctl.stderr
        assert ctl.proc.returncode == 0, ctl.stderr
    finally:
        if plant is not None:
            plant.stop()
        ctl.stop()
        listener.close()


def test_foreign_command_publisher(tmp_path: Path) -> None:
    force = 123.5
    listener = _Listener(effort=force)
    plant = None
    try:
        summary = tmp_path / "plant.json"
        plant = NodeProc("plant", ["--ros-args", *SCENARIO, "-p", f"summary_path:={summary}"], tmp_path)
        assert plant.wait(60.0) == 0, plant.stderr
        s = json.loads(summary.read_text())
        assert s["applied_command_min_n"] == s["applied_command_max_n"] == force
        assert s["applied_command_last_n"] == force
        assert 0.0 < s["commanded_fraction"] <= 1.0
        assert s["wall_s"] >= DURATION * (1 - 1e-3)
    finally:
        if plant is not None:
            plant.stop()
        listener.close()


def test_consumers_follow_a_realtime_plant_by_themselves(tmp_path: Path) -> None:
    """recorder, metrics and controller given no arguments but where to write take the real-time plant's
    configuration, see that it is real time and go live: every node exits 0, the bag holds every sensor
    sample, and `compactor analyze` of it agrees with the metrics node (both resample the same stamps)."""
    import subprocess
    import sys

    bag, summary = tmp_path / "bag", tmp_path / "m.json"
    procs = {
        "recorder": NodeProc("recorder", ["--ros-args", "-p", f"bag_path:={bag}"], tmp_path),
        "metrics": NodeProc("metrics", ["--ros-args", "-p", f"summary_path:={summary}"], tmp_path),
        "controller": NodeProc("controller", [], tmp_path),
    }
    try:
        procs["plant"] = NodeProc("plant", ["--ros-args", *SCENARIO], tmp_path)
        for name, p in procs.items():
            assert p.wait(90) == 0, f"{name}: {p.stderr[-2000:]}"
        assert "live" in procs["controller"].stderr
    finally:
        for p in procs.values():
            p.stop()
    n = round(DURATION / 0.001)
    from compactor_ros.bag.reader import list_topics, read_imu

    assert "/seat/imu" in list_topics(bag)
    imu = read_imu(bag, "/seat/imu")
    assert abs(imu.stamp0_ns / 1e9 - time.time()) < 120  # wall-clock stamps
    s = json.loads(summary.read_text())
    assert s["complete"] is True and s["samples"] >= n - 2
    out = subprocess.run([str(Path(sys.executable).parent / "compactor"), "analyze", str(bag), "--json"],
                         capture_output=True, text=True, timeout=120, check=True)
    rec = json.loads(out.stdout)
    rec = rec[0] if isinstance(rec, list) else rec
    assert abs(rec["a_w"] - s["a_w"]) / s["a_w"] < 1e-3, (rec["a_w"], s["a_w"])

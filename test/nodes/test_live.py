"""Live sensor mode: a real seat IMU (an rclpy publisher written here) into metrics and controller.

The publisher stands for an IMU driver: 500 Hz, wall-clock stamps with ±0.3 ms jitter, a 2 Hz sine of
amplitude A on ``linear_acceleration.z`` (+ g, REP-145), best effort (``qos_profile_sensor_data``, what most
drivers use) on one topic and reliable on another. Two metrics nodes (remapped onto the two topics, no
floor IMU, nothing else given) must find the rate themselves and, stopped by SIGINT and SIGTERM, write a
summary whose a_w equals the r.m.s. of the weighted sine, A/√2·|W_k(2 Hz)|, with |W_k| computed here from
the ISO 2631-1 (Annex A) transfer function, not by the code under test. A controller in live mode with
``deflection_source:=estimate`` answers every seat sample. Every wait bounded, every process stopped by PID.
"""

from __future__ import annotations

import json
import math
import random
import signal
import time

import pytest

from test.nodes._procs import NodeProc, wait_until

rclpy = pytest.importorskip("rclpy")  # a third-party wheel, not this project's module
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

pytestmark = pytest.mark.graph

RATE_HZ, F_HZ, AMP, G = 500.0, 2.0, 1.0, 9.80665
DURATION_S = 12.0


def wk_magnitude(f: float) -> float:
    """|W_k(f)| of ISO 2631-1 Annex A: band limiting (0.4–100 Hz) × a-v transition × upward step."""
    p = 2j * math.pi * f
    w1, w2 = 2 * math.pi * 0.4, 2 * math.pi * 100.0
    w3 = w4 = 2 * math.pi * 12.5
    q4 = 0.63
    w5, q5, w6, q6 = 2 * math.pi * 2.37, 0.91, 2 * math.pi * 3.35, 0.91
    hh = 1 / (1 + math.sqrt(2) * w1 / p + (w1 / p) ** 2)
    hl = 1 / (1 + math.sqrt(2) * p / w2 + (p / w2) ** 2)
    ht = (1 + p / w3) / (1 + p / (q4 * w4) + (p / w4) ** 2)
    hs = (1 + p / (q5 * w5) + (p / w5) ** 2) / (1 + p / (q6 * w6) + (p / w6) ** 2) * (w5 / w6) ** 2
    return abs(hh * hl * ht * hs)


def _imu(t_ns: int, z: float, frame: str) -> Imu:
    m = Imu()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.orientation_covariance[0] = -1.0
    m.angular_velocity_covariance[0] = -1.0
    m.linear_acceleration.z = z
    return m


@pytest.fixture(scope="module")
def live(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("live")
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = Node("my_seat_imu_driver", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {"be": node.create_publisher(Imu, "/be_seat/imu", qos_profile_sensor_data),
            "rel": node.create_publisher(Imu, "/rel_seat/imu", reliable),
            "g": node.create_publisher(Imu, "/g_seat/imu", qos_profile_sensor_data),  # a driver in g
            "q": node.create_publisher(Imu, "/q_seat/imu", qos_profile_sensor_data),  # a 10 ms stamp clock
            "ctl_seat": node.create_publisher(Imu, "/ctl/seat_imu", reliable),
            "ctl_floor": node.create_publisher(Imu, "/ctl/floor_imu", reliable)}
    cmds: list[int] = []

    def on_cmd(m: JointState) -> None:
        cmds.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)

    cmd_sub = node.create_subscription(JointState, "/ctl/command", on_cmd, reliable)
    running: list[tuple[str, dict[str, str]]] = []

    def on_metrics(m: DiagnosticArray) -> None:
        st = m.status[0]
        if st.name == "metrics/running":
            running.append((st.hardware_id, {kv.key: kv.value for kv in st.values}))

    node.create_subscription(DiagnosticArray, "/metrics", on_metrics, QoSProfile(depth=100))
    procs = {
        "metrics_be": NodeProc("metrics", ["--ros-args", "-r", "__node:=metrics_be", "-r",
                                           "/seat/imu:=/be_seat/imu", "-p", f"summary_path:={d / 'be.json'}"],
                               d, "metrics_be"),
        "metrics_rel": NodeProc("metrics", ["--ros-args", "-r", "__node:=metrics_rel", "-r",
                                            "/seat/imu:=/rel_seat/imu", "-p",
                                            f"summary_path:={d / 'rel.json'}"], d, "metrics_rel"),
        "metrics_g": NodeProc("metrics", ["--ros-args", "-r", "__node:=metrics_g", "-r",
                                          "/seat/imu:=/g_seat/imu", "-p", f"summary_path:={d / 'g.json'}"],
                              d, "metrics_g"),
        "metrics_q": NodeProc("metrics", ["--ros-args", "-r", "__node:=metrics_q", "-r",
                                          "/seat/imu:=/q_seat/imu", "-p", f"summary_path:={d / 'q.json'}"],
                              d, "metrics_q"),
        "controller": NodeProc("controller", [
            "--ros-args", "-p", "use_sim_time:=false", "-p", "deflection_source:=estimate",
            "-p", "overrides:=[run.seat=sac+nss]", "-p", "sensor_qos:=reliable",
            "-r", "/seat/imu:=/ctl/seat_imu", "-r", "/cab_floor/imu:=/ctl/floor_imu",
            "-r", "/seat/command:=/ctl/command"], d),
    }
    out: dict = {"dir": d}
    try:
        def matched() -> bool:
            ex.spin_once(timeout_sec=0.01)
            return all(p.get_subscription_count() >= 1 for p in pubs.values()) and \
                cmd_sub.get_publisher_count() >= 1
        assert wait_until(matched, 90.0, step=0.0), {n: p.stderr for n, p in procs.items()}
        rng = random.Random(5)
        n = int(DURATION_S * RATE_HZ)
        t0_wall = time.time_ns()
        t0_mono = time.monotonic()
        seat_stamps = []
        for k in range(n):
            while time.monotonic() < t0_mono + k / RATE_HZ:
                ex.spin_once(timeout_sec=0.0005)
            t_ns = t0_wall + round(k * 1e9 / RATE_HZ + rng.uniform(-0.3e6, 0.3e6))  # stamp jitter
            tau = (t_ns - t0_wall) / 1e9
            z = AMP * math.sin(2 * math.pi * F_HZ * tau) + G
            pubs["be"].publish(_imu(t_ns, z, "seat"))
            pubs["rel"].publish(_imu(t_ns, z, "seat"))
            pubs["g"].publish(_imu(t_ns, z / G, "seat"))
            pubs["q"].publish(_imu(t0_wall + (t_ns - t0_wall) // 10_000_000 * 10_000_000, z, "seat"))
            # the controller's pair: the floor first (it is held until the seat sample at that stamp)
            pubs["ctl_floor"].publish(_imu(t_ns, G + 0.3 * math.sin(2 * math.pi * 7.0 * tau), "cab_floor"))
            pubs["ctl_seat"].publish(_imu(t_ns, z, "seat"))
            seat_stamps.append(t_ns)
        wait_until(lambda: (ex.spin_once(timeout_sec=0.01), len(cmds) >= n)[1], 20.0, step=0.0)
        out["wall_s"] = time.monotonic() - t0_mono
        # the summary on request: std_srvs/srv/Trigger ~/summary of the node (remapped name metrics_be)
        from std_srvs.srv import Trigger

        client = node.create_client(Trigger, "/metrics_be/summary")
        assert client.wait_for_service(timeout_sec=20.0)
        fut = client.call_async(Trigger.Request())
        wait_until(lambda: (ex.spin_once(timeout_sec=0.01), fut.done())[1], 20.0, step=0.0)
        out["trigger"] = fut.result()
        t_stop = time.monotonic()
        procs["metrics_be"].signal(signal.SIGINT)
        procs["metrics_rel"].signal(signal.SIGTERM)
        procs["metrics_g"].signal(signal.SIGINT)
        procs["metrics_q"].signal(signal.SIGINT)
        procs["controller"].signal(signal.SIGINT)
        out["codes"] = {k: p.wait(30.0) for k, p in procs.items()}
        out["stop_s"] = time.monotonic() - t_stop
        out["stderr"] = {k: p.stderr for k, p in procs.items()}
        out["seat_stamps"], out["cmds"], out["running"] = seat_stamps, list(cmds), list(running)
    finally:
        for p in procs.values():
            p.stop()
        ex.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return out


def test_wk_formula_matches_the_standard_table() -> None:
    """The independent |W_k| against ISO 2631-1 Table 3 (2 Hz: 531/1000, 10 Hz: 988/1000, 0.5 Hz: 418)."""
    assert wk_magnitude(2.0) == pytest.approx(0.531, abs=0.003)
    assert wk_magnitude(10.0) == pytest.approx(0.988, abs=0.005)
    assert wk_magnitude(0.5) == pytest.approx(0.418, abs=0.005)


@pytest.mark.parametrize("which", ["be", "rel"])
def test_metrics_live_seat_imu_alone_summary_on_signal(live, which: str) -> None:
    name = f"metrics_{which}"
    err = live["stderr"][name]
    assert live["codes"][name] == 0 and "Traceback" not in err, err
    s = json.loads((live["dir"] / f"{which}.json").read_text())
    truth = AMP / math.sqrt(2.0) * wk_magnitude(F_HZ)
    assert s["a_w"] == pytest.approx(truth, rel=0.02), (s["a_w"], truth)
    assert s["fs_hz"] == RATE_HZ and s["mode"].startswith("live") and "seat IMU only" in s["mode"]
    assert s["topic"] == f"/{which}_seat/imu"  # the topic actually subscribed, after remapping
    assert not {"model", "seat", "seed", "config_digest"} & set(s)  # no simulation labels on live data
    assert s["seat_value"] is None and s["samples"] >= 0.95 * DURATION_S * RATE_HZ
    assert "summary written" in err
    # running values on /metrics every publish_period (1 s) of data time, labelled with the topic
    mine = [kv for hw, kv in live["running"] if hw == f"/{which}_seat/imu"]
    assert len(mine) >= DURATION_S - 2
    assert float(mine[-1]["a_w [m/s^2]"]) == pytest.approx(truth, rel=0.05)


def test_an_imu_publishing_g_gets_no_verdict(live) -> None:
    """The same signal published in g (against REP-103): the node subtracts g [m/s²] as REP-145 says, the mean
    left is 1 - g; it says so within the first second and its summary withholds every verdict (ACC_UNIT)."""
    err = live["stderr"]["metrics_g"]
    assert live["codes"]["metrics_g"] == 0 and "Traceback" not in err, err
    early = [ln for ln in err.splitlines() if "ACC_UNIT" in ln and "the first 0.5 s" in ln]
    assert early and "publishing g" in early[0], err
    s = json.loads((live["dir"] / "g.json").read_text())
    assert "ACC_UNIT" in {w["code"] for w in s["warnings"]} and s["valid"] is False
    assert s["comfort"].startswith("not evaluated") and s["health_zone"].startswith("not evaluated")


def test_stamps_on_a_coarser_clock_are_said_at_once(live) -> None:
    """A 500 Hz IMU stamped on a 10 ms clock: four stamps in five repeat. The node says so from its first
    0.5 s (every repeat is a sensor fault and excluded), and gives no verdict from what is left."""
    err = live["stderr"]["metrics_q"]
    assert "Traceback" not in err, err
    early = [ln for ln in err.splitlines() if "stamps repeat or go back" in ln]
    assert early and "coarser than the sample interval" in early[0], err
    path = live["dir"] / "q.json"
    if path.exists():  # what is left may be a summary without a verdict, or none at all
        s = json.loads(path.read_text())
        assert s["valid"] is False and str(s["comfort"]).startswith("not evaluated"), s
    else:
        assert "nothing can be evaluated" in err or "no summary" in err, err


def test_metrics_summary_on_request(live) -> None:
    r = live["trigger"]
    assert r is not None and r.success
    s = json.loads(r.message)
    assert s["final"] is False and s["topic"] == "/be_seat/imu"
    assert s["a_w"] == pytest.approx(AMP / math.sqrt(2.0) * wk_magnitude(F_HZ), rel=0.02)


def test_controller_live_estimate_answers_every_sample(live) -> None:
    err = live["stderr"]["controller"]
    assert live["codes"]["controller"] == 0 and "Traceback" not in err, err
    assert "live" in err
    assert sorted(live["cmds"]) == live["seat_stamps"]  # one command per seat sample, its stamp echoed
    assert live["stop_s"] < 10.0

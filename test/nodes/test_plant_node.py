"""plant node in-process with a fake plant and a fake controller: lock-step order, zero-order hold,
REP-145 messages, bounded timeouts with fallback, free-running, final status."""

from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, TransitionEvent
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState

from compactor_ros.errors import ConfigError
from compactor_ros.model import Measurement
from compactor_ros.nodes import _convert as cv
from compactor_ros.nodes import _qos
from compactor_ros.nodes.plant_node import PlantNode

G = 9.81


M = Measurement  # the plant contract (model/plant.py): the fake plant returns the real type


class FakePlant:
    """k-th measurement is a known function of k; records the command each step was integrated with."""

    def __init__(self, n_warmup: int, n_record: int, dt_ns: int = 1_000_000) -> None:
        self.n_warmup, self.n_record, self.dt_ns = n_warmup, n_record, dt_ns
        self.k = 0
        self.applied: list[float] = []

    def _m(self, u: float) -> M:
        k = self.k
        return M(k * self.dt_ns / 1e9, math.sin(0.01 * k), 0.5 * math.cos(0.01 * k), 1e-4 * k, -2e-3 * k,
                 3e-3 * k, 800.0 + k, u)

    def reset(self) -> M:
        self.k = 0
        return self._m(0.0)

    def step(self, u: float) -> M:
        self.applied.append(u)
        self.k += 1
        return self._m(u)


class FakeController(Node):
    """Replies u = 1000 * e to every suspension sample, except the stamps in ``silent``."""

    def __init__(self, context, silent: set[int] = frozenset(), reply: str = "cdr",
                 inactive: tuple[int, int] | None = None, values: dict[int, float] | None = None) -> None:
        # named as the plant's wait_for entry: an unmanaged node counts as ready once it is there
        super().__init__("controller", context=context)
        self.silent = silent
        # (from, to) stamps: deactivated at the first (its transition event instead of a reply), silent
        # until the second, then active again (the event, and replies)
        self.inactive = inactive
        self.values = values or {}  # stamp -> the value sent instead of the law's (a NaN, an inf)
        self.events = self.create_publisher(TransitionEvent, "/controller/transition_event", 10)
        self.reply = reply
        self.pub = self.create_publisher(JointState, "/seat/command", _qos.COMMAND_QOS)
        self.seen: list[int] = []
        self.create_subscription(JointState, "/seat/suspension", self._cb, _qos.SENSOR_QOS)
        self.create_subscription(DiagnosticArray, "/run/status", lambda _m: None, _qos.topic_qos("status"))
        self.ack = self.create_publisher(cv.MSG_CLASSES["std_msgs/msg/Header"], "/run/ack", _qos.ACK_QOS)
        self.ack.publish(cv.ack_msg("controller", cv.ACK_NONE_NS))

    def _event(self, start: str, goal: str) -> None:
        self.events.publish(TransitionEvent(start_state=State(label=start), goal_state=State(label=goal)))

    def _cb(self, msg: JointState) -> None:
        t = cv.stamp_ns(msg.header.stamp)
        self.seen.append(t)
        if t in self.silent:
            return
        if self.inactive is not None:
            off, on = self.inactive
            if t == off:
                self._event("active", "deactivating")
                self._event("deactivating", "inactive")
            if off <= t < on:
                return
            if t >= on and t - 1_000_000 < on:
                self._event("activating", "active")
        u = self.values.get(t, 1000.0 * msg.position[0])
        if self.reply == "cdr":  # the controller's own bytes
            self.pub.publish(cv.command_cdr(t, u))
        else:  # another controller's layout (rclpy's serializer): the plant finds the actuator by name
            self.pub.publish(JointState(header=msg.header, name=["brake", "seat_actuator"],
                                        position=[0.0, 0.0], effort=[-5.0, u]))


class Sink(Node):
    def __init__(self, context) -> None:
        super().__init__("sink", context=context)
        self.imu: list[Imu] = []
        self.floor: list[Imu] = []
        self.susp: list[JointState] = []
        self.status: list[DiagnosticArray] = []
        self.create_subscription(Imu, "/seat/imu", self.imu.append, _qos.SENSOR_QOS)
        self.create_subscription(Imu, "/cab_floor/imu", self.floor.append, _qos.SENSOR_QOS)
        self.create_subscription(JointState, "/seat/suspension", self.susp.append, _qos.SENSOR_QOS)
        self.create_subscription(DiagnosticArray, "/run/status", self.status.append, _qos.topic_qos("status"))


def _params(seat: str, **extra) -> list[Parameter]:
    ov = [f"run.seat={seat}", "run.duration_s=1.0", "run.warmup_s=0.0", "run.model=1d"]
    p = [Parameter("overrides", value=ov), Parameter("progress_period", value=0.0),
         Parameter("executor", value="single")]
    return p + [Parameter(k, value=v) for k, v in extra.items()]


@pytest.mark.parametrize("reply", ["cdr", "other_layout"])
def test_lockstep_order_and_messages(ctx, reply: str) -> None:
    fake = FakePlant(0, 1000)
    plant = ctx.add(PlantNode(plant=fake, context=ctx.context, parameter_overrides=_params(
        "sac", wait_for=["controller"], start_timeout=10.0)))
    ctrl = ctx.add(FakeController(ctx.context, reply=reply))
    sink = ctx.add(Sink(ctx.context))
    assert ctx.spin_until(lambda: plant.pub["seat_imu"].get_subscription_count() >= 1
                          and plant.pub["suspension"].get_subscription_count() >= 2, 5.0)
    assert plant.run(ctx.executor) == 0
    ctx.spin_for(0.3)
    assert plant.misses == 0
    n = 1000
    assert ctrl.seen == [k * 1_000_000 for k in range(n)]
    # zero-order hold: step k integrated with the reply to sample k (u_k = 1000 e_k, e_k = 1e-4 k)
    assert len(fake.applied) == n - 1
    assert fake.applied == pytest.approx([1000.0 * 1e-4 * k for k in range(n - 1)], rel=1e-12)
    assert len(sink.imu) == len(sink.floor) == len(sink.susp) == n
    m = sink.imu[10]
    assert cv.stamp_ns(m.header.stamp) == 10_000_000 and m.header.frame_id == "seat"
    assert m.linear_acceleration.z == pytest.approx(math.sin(0.1) + G, rel=1e-15)  # REP-145: + g
    assert m.orientation_covariance[0] == -1.0 and m.angular_velocity_covariance[0] == -1.0
    assert list(m.linear_acceleration_covariance) == [0.0] * 9  # unknown
    assert sink.floor[10].header.frame_id == "cab_floor"
    assert sink.floor[10].linear_acceleration.z == pytest.approx(0.5 * math.cos(0.1) + G, rel=1e-15)
    js = sink.susp[10]
    assert list(js.name) == ["seat_suspension", "seat_heave"]
    assert js.position[0] == pytest.approx(1e-3) and math.isnan(js.position[1])
    assert list(js.velocity) == pytest.approx([-2e-2, 3e-2])
    assert list(js.effort) == pytest.approx([810.0, 0.0])
    final = sink.status[-1].status[0]
    kv = {x.key: x.value for x in final.values}
    assert final.message == "finished" and kv["steps_total"] == "1000" and kv["misses"] == "0"
    assert cv.stamp_ns(sink.status[-1].header.stamp) == (n - 1) * 1_000_000


@pytest.mark.parametrize("fallback,expect", [("zero", 0.0), ("hold", 1000.0 * 1e-4 * 4)])
def test_timeout_falls_back_counts_and_goes_on(ctx, fallback: str, expect: float) -> None:
    fake = FakePlant(0, 1000)
    plant = ctx.add(PlantNode(plant=fake, context=ctx.context, parameter_overrides=_params(
        "sac+nss", reply_timeout=0.05, fallback=fallback, wait_for=["controller"], start_timeout=10.0)))
    ctx.add(FakeController(ctx.context, silent={5_000_000, 6_000_000}))
    assert plant.run(ctx.executor) == 4  # complete, with steps on the fallback: said in the exit code
    assert plant.misses == 2
    assert plant.fallback_reason() == "replies timed out (0.05 s), the first at t = 0.005 s"
    assert fake.applied[5] == expect and fake.applied[6] == expect
    assert fake.applied[7] == pytest.approx(1000.0 * 1e-4 * 7)  # back in lock-step; stale replies dropped


@pytest.mark.parametrize("fallback,expect", [("zero", 0.0), ("hold", 1000.0 * 1e-4 * 4)])
def test_a_non_finite_command_is_never_applied(ctx, fallback: str, expect: float) -> None:
    """A controller that answers NaN or inf (a division by zero in a user's law): the model never gets it
    (it would diverge and end the run with a wrong cause); the step runs on the fallback, counted and named,
    and the run goes on in lock-step."""
    fake = FakePlant(0, 1000)
    plant = ctx.add(PlantNode(plant=fake, context=ctx.context, parameter_overrides=_params(
        "sac", fallback=fallback, wait_for=["controller"], start_timeout=10.0)))
    ctx.add(FakeController(ctx.context, values={5_000_000: math.nan, 6_000_000: math.inf}))
    assert plant.run(ctx.executor) == 4
    assert plant.misses == 2 and all(math.isfinite(u) for u in fake.applied)
    assert fake.applied[5] == expect and fake.applied[6] == expect
    assert fake.applied[7] == pytest.approx(1000.0 * 1e-4 * 7)
    assert plant.fallback_reason() == "the controller sent 2 non-finite command(s), the first for t = 0.005 s"


def test_controller_deactivated_mid_lockstep_run_falls_back_without_waiting(ctx) -> None:
    """The controller's transition event (active -> inactive) at t = 0.3 s: the plant applies the fallback at
    once instead of waiting reply_timeout per step, says why, and waits for replies again once the
    controller is active (its replies are applied from then on)."""
    fake = FakePlant(0, 1000)
    plant = ctx.add(PlantNode(plant=fake, context=ctx.context, parameter_overrides=_params(
        "sac", reply_timeout=5.0, wait_for=["controller"], start_timeout=10.0)))
    ctx.add(FakeController(ctx.context, inactive=(300_000_000, 600_000_000)))
    t0 = time.monotonic()
    assert plant.run(ctx.executor) == 4  # steps on the fallback: said in the exit code
    assert time.monotonic() - t0 < 4.0  # not one 5 s reply timeout
    assert plant.fallback_reason() == "the controller was deactivated at t = 0.300 s"
    reply = [1000.0 * 1e-4 * k for k in range(999)]
    assert fake.applied[:300] == pytest.approx(reply[:300], rel=1e-12)
    # from step 300 the fallback (zero) until the controller is active again (in one process its event
    # comes after the samples it has queued meanwhile), then its replies again, to the end
    back = next(k for k in range(300, 999) if fake.applied[k] != 0.0)
    assert 600 <= back < 999 and fake.applied[300:back] == [0.0] * (back - 300)
    assert plant.misses == back - 300
    assert fake.applied[back:] == pytest.approx(reply[back:], rel=1e-12)


def test_free_runs_without_controller(ctx) -> None:
    fake = FakePlant(200, 1000)
    plant = ctx.add(PlantNode(plant=fake, context=ctx.context, parameter_overrides=[
        Parameter("overrides", value=["run.seat=nss", "run.duration_s=1.0", "run.warmup_s=0.2"]),
        Parameter("progress_period", value=0.0)]))
    assert plant._cmd_sub is None
    assert plant.run(ctx.executor) == 0
    assert fake.applied == [0.0] * 1199 and plant.misses == 0


def test_step_count_mismatch_and_bad_parameters(ctx) -> None:
    with pytest.raises(Exception, match="step counts"):  # at configure
        ctx.add(PlantNode(plant=FakePlant(0, 999), context=ctx.context,
                          parameter_overrides=_params("passive")))
    with pytest.raises(ConfigError, match="reply_timeout"):  # at declaration
        PlantNode(plant=FakePlant(0, 1000), context=ctx.context,
                  parameter_overrides=_params("passive", reply_timeout=1000.0))
    with pytest.raises(ConfigError, match="fallback"):
        PlantNode(plant=FakePlant(0, 1000), context=ctx.context,
                  parameter_overrides=_params("passive", fallback="panic"))


def test_remapping_and_noise_variance(ctx) -> None:
    import rclpy

    plant = ctx.add(PlantNode(plant=FakePlant(0, 1000), context=ctx.context,
                              cli_args=["--ros-args", "-r", "/seat/imu:=/sim/seat_imu"],
                              parameter_overrides=_params("passive", imu_noise_variance=0.04)))
    assert plant.pub["seat_imu"].topic_name == "/sim/seat_imu"
    got: list[Imu] = []
    sub = ctx.add(Node("remap_sink", context=ctx.context))
    sub.create_subscription(Imu, "/sim/seat_imu", got.append, _qos.SENSOR_QOS)
    assert ctx.spin_until(lambda: plant.pub["seat_imu"].get_subscription_count() >= 1, 5.0)
    plant._feed.refresh()  # what a run does at its start: look up which step topics have readers
    plant._feed.publish(0, FakePlant(0, 1).reset())
    assert ctx.spin_until(lambda: len(got) == 1, 5.0)
    cov = list(got[0].linear_acceleration_covariance)
    assert cov[0] == cov[4] == cov[8] == pytest.approx(0.04) and cov[1] == 0.0
    del rclpy


def test_controller_gone_falls_back_without_waiting(ctx) -> None:
    """After a miss with no command publisher matched, the plant does not wait a timeout per step."""
    import time

    fake = FakePlant(0, 1000)
    plant = ctx.add(PlantNode(plant=fake, context=ctx.context, parameter_overrides=_params(
        "sac", reply_timeout=0.2, fallback="zero", start_timeout=0.0)))
    t0 = time.monotonic()
    assert plant.run(ctx.executor) == 4
    assert plant.misses == 1000 and fake.applied == [0.0] * 999
    assert plant.fallback_reason() == "no controller ever answered"
    assert time.monotonic() - t0 < 5.0  # one timeout, not 1000 x 0.2 s

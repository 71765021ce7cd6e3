"""The lock-step hot path (compactor_ros/nodes/_lockstep.py) against independent serializers.

Truths: rosbags' CDR deserializer (the fields of every pre-serialised message), the general encoders of
compactor_ros.bag.cdr (byte equality: the bag and the comfort numbers cannot change), and rclpy's own
deserializer for the batch (a valid std_msgs/msg/UInt8MultiArray whose data frames every record).
"""

from __future__ import annotations

import math
import random

import pytest
from rosbags.typesys import Stores, get_typestore

from compactor_ros.bag.cdr import cdr_clock, cdr_imu, cdr_joint_state
from compactor_ros.nodes._lockstep import (
    STEP_KEYS,
    ClockCdr,
    CommandCdr,
    ImuCdr,
    JointStateCdr,
    PlantFeed,
    StepBatch,
    StepRecord,
    unpack_steps,
)

TS = get_typestore(Stores.ROS2_JAZZY)
RNG = random.Random(11)
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 30_500_000_000, *(RNG.randrange(0, 10**13) for _ in range(200))]


def _stamp(st) -> int:
    return st.sec * 1_000_000_000 + st.nanosec


@pytest.mark.parametrize("frame,cov", [("seat", None), ("cab_floor", None),
                                       ("seat", (0.25, 0, 0, 0, 0.25, 0, 0, 0, 0.25))])
def test_imu_template_fields_and_bytes(frame: str, cov) -> None:
    tmpl = ImuCdr(frame, cov)
    for t in STAMPS:
        z = RNG.uniform(-200.0, 200.0)
        data = tmpl.pack(t, z)
        msg = TS.deserialize_cdr(data, "sensor_msgs/msg/Imu")
        assert _stamp(msg.header.stamp) == t and msg.header.frame_id == frame
        assert msg.linear_acceleration.z == z and msg.linear_acceleration.x == 0.0
        assert msg.orientation_covariance[0] == -1.0 and msg.angular_velocity_covariance[0] == -1.0
        assert list(msg.linear_acceleration_covariance) == list(cov or (0.0,) * 9)
        assert data == cdr_imu(t, frame, z, cov)


def test_joint_state_templates_fields_and_bytes() -> None:
    susp = JointStateCdr(["seat_suspension", "seat_heave"], 2, 2, 2)
    cmd = JointStateCdr(["seat_actuator"], 0, 0, 1)
    for t in STAMPS:
        e, z, ec, v, f, u = (RNG.uniform(-1e3, 1e3) for _ in range(6))
        data = susp.pack(t, (e, z), (ec, v), (f, 0.0))
        msg = TS.deserialize_cdr(data, "sensor_msgs/msg/JointState")
        assert _stamp(msg.header.stamp) == t and list(msg.name) == ["seat_suspension", "seat_heave"]
        assert list(msg.position) == [e, z] and list(msg.velocity) == [ec, v] and list(msg.effort) == [f, 0.0]
        assert data == cdr_joint_state(t, ["seat_suspension", "seat_heave"], (e, z), (ec, v), (f, 0.0))
        data = cmd.pack(t, (u,))
        msg = TS.deserialize_cdr(data, "sensor_msgs/msg/JointState")
        assert list(msg.name) == ["seat_actuator"] and len(msg.position) == 0 and list(msg.effort) == [u]
        assert data == cdr_joint_state(t, ["seat_actuator"], (), (), (u,))
    nan = susp.pack(5, (0.1, math.nan), (0.0, 0.0), (0.0, 0.0))
    assert math.isnan(TS.deserialize_cdr(nan, "sensor_msgs/msg/JointState").position[1])


@pytest.mark.parametrize("cov", [None, (0.25, 0, 0, 0, 0.25, 0, 0, 0, 0.25)])
def test_step_record_is_the_four_messages_as_batch_records(cov) -> None:
    """One pack = the records [clock][suspension][floor_imu][seat_imu] of the general encoders."""
    joints = ["seat_suspension", "seat_heave"]
    rec = StepRecord(joints, cov)
    for t in STAMPS:
        e, z, ec, v, f, af, a_s = (RNG.uniform(-1e3, 1e3) for _ in range(7))
        data = rec.pack(t, e, z, ec, v, f, af, a_s)
        msgs = [cdr_clock(t), cdr_joint_state(t, joints, (e, z), (ec, v), (f, 0.0)),
                cdr_imu(t, "cab_floor", af, cov), cdr_imu(t, "seat", a_s, cov)]
        assert [data[sl] for sl in rec.slices] == msgs
        batch = _Pub()
        b = StepBatch(batch, every=1)
        b.extend([data], 4)
        b.flush()
        assert list(unpack_steps(batch.sent[0])) == list(enumerate(msgs))
    nan = rec.pack(5, 0.1, math.nan, 0.0, 0.0, 0.0, 9.81, 9.81)
    assert math.isnan(TS.deserialize_cdr(nan[rec.slices[1]], "sensor_msgs/msg/JointState").position[1])


def test_command_cdr_is_the_general_encoders_bytes() -> None:
    cmd = CommandCdr(["seat_actuator"])
    for t in STAMPS:
        u = RNG.uniform(-2e3, 2e3)
        assert cmd.pack(t, u) == cdr_joint_state(t, ["seat_actuator"], (), (), (u,))


def test_clock_template() -> None:
    c = ClockCdr()
    for t in STAMPS:
        assert _stamp(TS.deserialize_cdr(c.pack(t), "rosgraph_msgs/msg/Clock").clock) == t
        assert c.pack(t) == cdr_clock(t)


class _Pub:
    def __init__(self, readers: int = 1) -> None:
        self.sent: list[bytes] = []
        self.readers = readers

    def publish(self, data: bytes) -> None:
        self.sent.append(data)

    def get_subscription_count(self) -> int:
        return self.readers


def test_batch_round_trip_is_a_uint8_multiarray() -> None:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import UInt8MultiArray

    pub = _Pub()
    b = StepBatch(pub, every=3)
    recs = []
    for _k in range(7):
        for key in range(len(STEP_KEYS)):
            data = bytes(RNG.randrange(256) for _ in range(RNG.randrange(0, 400)))
            b.add(key, data)
            recs.append((key, data))
        b.step()
    assert len(pub.sent) == 2  # after steps 3 and 6
    b.flush()
    b.flush()  # nothing pending: nothing sent
    assert len(pub.sent) == 3
    got = [r for msg in pub.sent for r in unpack_steps(msg)]
    assert got == recs
    for msg in pub.sent:
        m = deserialize_message(msg, UInt8MultiArray)
        assert len(m.layout.dim) == 0 and bytes(m.data) == msg[16:]


class _Node:
    def create_publisher(self, _type, _topic, _qos):
        return _Pub()


class _M:
    def __init__(self, **kw: float) -> None:
        self.__dict__.update(kw)


def test_plant_feed_sends_the_same_bytes_on_topics_and_in_the_batch() -> None:
    pubs = {k: _Pub() for k in ("clock", "suspension", "floor_imu", "seat_imu")}
    feed = PlantFeed(_Node(), pubs, 9.81, None, every=2, topic="/run/steps",
                     joints=["seat_suspension", "seat_heave"])
    m = _M(e=0.01, z_s=0.2, ec=-0.3, seat_vel=0.4, force=12.5, floor_acc=1.5, seat_acc=-0.5)
    feed.publish(0, m, clock=True)
    feed.command(b"\x00\x01\x00\x00cmd0")
    feed.step()
    feed.publish(1_000_000, m, clock=False)
    feed.step()
    assert pubs["seat_imu"].sent[0] == cdr_imu(0, "seat", -0.5 + 9.81)
    assert pubs["floor_imu"].sent[1] == cdr_imu(1_000_000, "cab_floor", 1.5 + 9.81)
    assert pubs["suspension"].sent[0] == cdr_joint_state(0, ["seat_suspension", "seat_heave"], (0.01, 0.2),
                                                         (-0.3, 0.4), (12.5, 0.0))
    assert len(pubs["clock"].sent) == 1
    recs = list(unpack_steps(pubs["steps"].sent[0]))
    assert [STEP_KEYS[k] for k, _ in recs] == ["clock", "suspension", "floor_imu", "seat_imu", "command",
                                              "suspension", "floor_imu", "seat_imu"]
    sent = {k: list(p.sent) for k, p in pubs.items() if k != "steps"}
    for key, data in recs:
        if STEP_KEYS[key] != "command":
            assert data == sent[STEP_KEYS[key]].pop(0)
    assert feed.listeners("recorder", ("clock",)) == ("steps", "status")
    assert feed.listeners("controller", ("suspension", "status")) == ("suspension", "status")


def test_plant_feed_skips_topics_without_readers_until_one_subscribes() -> None:
    """A step topic with no matched reader is not published; a reader that subscribes mid-run receives it
    from the next look-up on; the batch carries every step either way."""
    pubs = {k: _Pub(readers=0) for k in ("clock", "suspension", "floor_imu", "seat_imu")}
    pubs["suspension"].readers = 1  # the controller
    feed = PlantFeed(_Node(), pubs, 9.81, None, every=1000, topic="/run/steps",
                     joints=["seat_suspension", "seat_heave"])
    n_steps = 3 * feed.refresh_every
    late = feed.refresh_every + 7  # a reader subscribes by hand at this step
    for k in range(n_steps):
        if k == late:
            pubs["seat_imu"].readers = 1
        m = _M(e=0.01 * k, z_s=0.2, ec=-0.3, seat_vel=0.4, force=12.5, floor_acc=1.5, seat_acc=-0.5 + k)
        feed.publish(k * 1_000_000, m, clock=True)
        feed.step()
    feed.flush()
    assert len(pubs["suspension"].sent) == n_steps
    assert pubs["clock"].sent == [] and pubs["floor_imu"].sent == []
    seat = pubs["seat_imu"].sent
    # received from the first look-up after it subscribed (at most refresh_every steps later) to the end
    assert 0 < len(seat) <= n_steps - late and len(seat) >= n_steps - late - feed.refresh_every
    first = n_steps - len(seat)
    assert seat == [cdr_imu(k * 1_000_000, "seat", -0.5 + k + 9.81) for k in range(first, n_steps)]
    recs = [(STEP_KEYS[key], data) for msg in pubs["steps"].sent for key, data in unpack_steps(msg)]
    assert [k for k, _ in recs] == ["clock", "suspension", "floor_imu", "seat_imu"] * n_steps
    assert [d for k, d in recs if k == "seat_imu"] == \
        [cdr_imu(k * 1_000_000, "seat", -0.5 + k + 9.81) for k in range(n_steps)]
    assert [d for k, d in recs if k == "clock"] == [cdr_clock(k * 1_000_000) for k in range(n_steps)]


def test_suspension_reader_fixed_layout_or_none() -> None:
    from compactor_ros.nodes._lockstep import SuspensionReader

    r = SuspensionReader(["seat_suspension", "seat_heave"])
    for t in STAMPS:
        e, z, ec, v, f = (RNG.uniform(-10.0, 10.0) for _ in range(5))
        data = cdr_joint_state(t, ["seat_suspension", "seat_heave"], (e, z), (ec, v), (f, 0.0))
        msg = TS.deserialize_cdr(data, "sensor_msgs/msg/JointState")
        assert r.read(data) == (_stamp(msg.header.stamp), msg.position[0], msg.velocity[0], msg.velocity[1])
    # any other layout is left to the general decoder
    assert r.read(cdr_joint_state(1, ["seat_heave", "seat_suspension"], (1, 2), (3, 4), (5, 6))) is None
    assert r.read(cdr_joint_state(1, ["seat_suspension", "seat_heave"], (1, 2, 3), (3, 4), (5, 6))) is None
    assert r.read(cdr_joint_state(1, ["seat_suspension"], (1,), (3,), (5,))) is None
    assert r.read(cdr_joint_state(1, ["seat_suspensiom", "seat_heave"], (1, 2), (3, 4), (5, 6))) is None
    # the same total length, other sequence lengths (velocity 1, effort 3): not the plant's layout
    assert r.read(cdr_joint_state(1, ["seat_suspension", "seat_heave"], (1, 2), (3,), (5, 6, 7))) is None
    le = cdr_joint_state(1, ["seat_suspension", "seat_heave"], (1, 2), (3, 4), (5, 6))
    assert r.read(b"\x00\x00" + le[2:]) is None  # big endian encapsulation


def test_command_reader_fixed_layout_or_none() -> None:
    from compactor_ros.nodes._lockstep import CommandReader

    r = CommandReader(["seat_actuator"])
    for t in STAMPS:
        u = RNG.uniform(-2e3, 2e3)
        data = cdr_joint_state(t, ["seat_actuator"], (), (), (u,))
        msg = TS.deserialize_cdr(data, "sensor_msgs/msg/JointState")
        assert r.read(data) == (_stamp(msg.header.stamp), msg.effort[0])
    assert r.read(cdr_joint_state(1, ["seat_actuatoR"], (), (), (2.0,))) is None
    assert r.read(cdr_joint_state(1, ["seat_actuator"], (1.0,), (), (2.0,))) is None
    assert r.read(cdr_joint_state(1, ["seat_actuator"], (), (), (2.0, 3.0))) is None

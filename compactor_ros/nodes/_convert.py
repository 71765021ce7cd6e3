"""Message <-> numbers at the node boundary (REP-103 SI units, REP-145 IMU convention, sim-time stamps).

The plant publishes the specific force ``z'' + g`` on ``linear_acceleration.z`` (a sensor at rest reads +g);
consumers subtract g (docs/graph.md, topics). Times: ``t_ns = k * dt_ns`` exactly, ``t = t_ns / 1e9`` (the
in-process loop uses the same arithmetic, so both paths see bit-identical times).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header

# the raw-CDR decoders of the nodes' raw subscriptions (one implementation, shared with the bag reader)
from compactor_ros.bag.cdr import (
    diagnostic_value_text,
    imu_z_from_cdr,
    joint_state_from_cdr,
    stamp_from_cdr,
)

__all__ = [
    "ACK_NONE_NS",
    "MSG_CLASSES",
    "ImuPublisherMsg",
    "ack_msg",
    "ack_ns",
    "clock_msg",
    "command_msg",
    "command_u",
    "diagnostic_array",
    "diagnostic_values",
    "imu_acc_z",
    "imu_z_from_cdr",
    "joint_state_from_cdr",
    "ns_to_time",
    "stamp_from_cdr",
    "stamp_ns",
    "suspension_msg",
    "suspension_values",
]

#: Message classes by ``pkg/msg/Type`` (no rosidl_runtime_py get_message in the wheels: explicit imports).
MSG_CLASSES: dict[str, Any] = {
    "rosgraph_msgs/msg/Clock": Clock,
    "sensor_msgs/msg/Imu": Imu,
    "sensor_msgs/msg/JointState": JointState,
    "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
    "std_msgs/msg/Header": Header,
}

SUSPENSION_JOINTS = ["seat_suspension", "seat_heave"]
ACTUATOR_JOINTS = ["seat_actuator"]
#: Ack stamp meaning "ready, nothing processed yet" (stamps are >= 0 in sim runs).
ACK_NONE_NS = -1


def ns_to_time(t_ns: int) -> Time:
    """builtin_interfaces/Time of ``t_ns`` [ns] (floor division keeps nanosec in [0, 1e9))."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


def stamp_ns(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def clock_msg(t_ns: int) -> Clock:
    return Clock(clock=ns_to_time(t_ns))


class ImuPublisherMsg:
    """A reusable sensor_msgs/Imu for one sensor frame (rclpy serialises at publish, so reuse is safe).

    Orientation and angular velocity are not provided (covariance[0] = -1, REP-145); the acceleration
    covariance is all zeros ("unknown") unless a noise variance [m²/s⁴] is given (then on the diagonal).
    """

    def __init__(self, frame_id: str, noise_variance: float = 0.0) -> None:
        m = Imu()
        m.header.frame_id = frame_id
        m.orientation.w = 1.0
        m.orientation_covariance[0] = -1.0
        m.angular_velocity_covariance[0] = -1.0
        if noise_variance > 0.0:
            for i in (0, 4, 8):
                m.linear_acceleration_covariance[i] = float(noise_variance)
        self.msg = m

    def fill(self, t_ns: int, acc_z_with_g: float) -> Imu:
        """Set the stamp [ns] and ``linear_acceleration.z`` [m/s², gravity included]."""
        self.msg.header.stamp = ns_to_time(t_ns)
        self.msg.linear_acceleration.z = float(acc_z_with_g)
        return self.msg


def imu_acc_z(msg: Imu) -> float:
    """``linear_acceleration.z`` [m/s²] as published (gravity included)."""
    return msg.linear_acceleration.z


def suspension_msg(t_ns: int, e: float, ec: float, seat_vel: float, force: float,
                   z_s: float = math.nan) -> JointState:
    """sensor_msgs/JointState ['seat_suspension', 'seat_heave']: position [e, z_s], velocity [e', z_s'],
    effort [force, 0] (m, m/s, N). z_s is NaN when the plant does not report it."""
    return JointState(
        header=Header(stamp=ns_to_time(t_ns)), name=SUSPENSION_JOINTS,
        position=[float(e), float(z_s)], velocity=[float(ec), float(seat_vel)], effort=[float(force), 0.0],
    )


def suspension_values(msg: JointState) -> tuple[float, float, float, float]:
    """(e [m], e' [m/s], z_s' [m/s], force [N]) from a suspension JointState (joint order by name)."""
    names = list(msg.name)
    i = names.index("seat_suspension") if "seat_suspension" in names else 0
    j = names.index("seat_heave") if "seat_heave" in names else None
    vel = msg.velocity
    return (float(msg.position[i]), float(vel[i]),
            float(vel[j]) if j is not None else math.nan, float(msg.effort[i]))


def command_msg(t_ns: int, u: float) -> JointState:
    """sensor_msgs/JointState ['seat_actuator'] with effort [u] (N), stamped with the step it answers."""
    return JointState(header=Header(stamp=ns_to_time(t_ns)), name=ACTUATOR_JOINTS, effort=[float(u)])


def command_u(msg: JointState) -> float:
    """The actuator force [N] of a command JointState."""
    return float(msg.effort[0])


def ack_msg(node_name: str, t_ns: int) -> Header:
    """std_msgs/Header ack: frame_id = the node, stamp = everything up to it has been processed."""
    return Header(stamp=ns_to_time(t_ns), frame_id=node_name)


def ack_ns(msg: Header) -> tuple[str, int]:
    return msg.frame_id, stamp_ns(msg.stamp)


def diagnostic_array(t_ns: int, name: str, values: Mapping[str, Any], message: str = "",
                     level: int = 0, hardware_id: str = "compactor_ros") -> DiagnosticArray:
    """A DiagnosticArray with one status whose KeyValues are ``values`` (floats in repr: round-trip)."""
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=hardware_id,
                          values=[KeyValue(key=str(k), value=diagnostic_value_text(v))
                                  for k, v in values.items()])
    return DiagnosticArray(header=Header(stamp=ns_to_time(t_ns)), status=[st])


def diagnostic_values(msg: DiagnosticArray, index: int = 0) -> tuple[str, str, dict[str, str]]:
    """(name, message, {key: value}) of one status of a DiagnosticArray."""
    st = msg.status[index]
    return st.name, st.message, {kv.key: kv.value for kv in st.values}


class ImuCallbacks:
    """Mixin: seat / floor Imu subscription callbacks (message or raw CDR) → ``_seat_sample(t_ns, z)`` and
    ``_floor_sample(t_ns, z)`` of the node (z = linear_acceleration.z, gravity included)."""

    def _seat_sample(self, t_ns: int, z: float) -> None:
        raise NotImplementedError

    def _floor_sample(self, t_ns: int, z: float) -> None:
        raise NotImplementedError

    def _on_seat(self, msg: Any) -> None:
        self._seat_sample(stamp_ns(msg.header.stamp), imu_acc_z(msg))

    def _on_seat_raw(self, data: bytes) -> None:
        self._seat_sample(*imu_z_from_cdr(data))

    def _on_floor(self, msg: Any) -> None:
        self._floor_sample(stamp_ns(msg.header.stamp), imu_acc_z(msg))

    def _on_floor_raw(self, data: bytes) -> None:
        self._floor_sample(*imu_z_from_cdr(data))

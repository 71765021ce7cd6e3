"""Bag I/O (rosbag2 MCAP, no rclpy): reader names here; the writer's names are added next to them."""

from compactor_ros.bag.reader import (
    ImuSeries,
    JointStateSeries,
    UniformSeries,
    iter_messages,
    iter_raw,
    list_topics,
    read_imu,
    read_joint_state,
)

__all__ = [
    "ImuSeries",
    "JointStateSeries",
    "UniformSeries",
    "iter_messages",
    "iter_raw",
    "list_topics",
    "read_imu",
    "read_joint_state",
]
